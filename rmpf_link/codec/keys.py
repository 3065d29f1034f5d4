"""Shared-secret key files: one passphrase per file, key = SHA-256(passphrase, UTF-8).

This is how MAVProxy derives a MAVLink 2 signing key from a passphrase, so one file can
serve both the target link HMAC and MAVLink signing. The file must be private to its
owner (no group/other permission bits). Neither the key nor the passphrase ever appears
in an exception message.
"""

from __future__ import annotations

import hashlib
import os
import stat
from pathlib import Path

KEY_BYTES = 32
MAX_KEY_FILE_BYTES = 4096


class KeyFileError(ValueError):
    """A key file is missing, unreadable, too permissive or holds no passphrase."""


def key_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte key SHA-256(passphrase encoded as UTF-8); the passphrase is used exactly as given."""
    if not isinstance(passphrase, str) or not passphrase:
        raise ValueError("passphrase must be a non-empty string")
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def load_key_file(path: str | os.PathLike[str]) -> bytes:
    """Read the passphrase in ``path`` (surrounding whitespace stripped) and return its key.

    Refuses (``KeyFileError``) a missing or non-regular file, one with any group/other
    permission bit (``mode & 0o077``), non-UTF-8 text, and an empty passphrase.
    """
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))  # a FIFO must not block us
    except FileNotFoundError:
        raise KeyFileError(f"key file {p}: not found") from None
    except OSError as exc:
        raise KeyFileError(f"key file {p}: cannot open ({exc.strerror})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise KeyFileError(f"key file {p}: not a regular file")
        mode = stat.S_IMODE(st.st_mode)
        if mode & 0o077:
            raise KeyFileError(
                f"key file {p}: mode {mode:04o} lets group or others access it; "
                f"fix with: chmod 600 {p}"
            )
        raw = os.read(fd, MAX_KEY_FILE_BYTES + 1)
    finally:
        os.close(fd)
    if len(raw) > MAX_KEY_FILE_BYTES:
        raise KeyFileError(f"key file {p}: larger than {MAX_KEY_FILE_BYTES} bytes, not a passphrase file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise KeyFileError(f"key file {p}: not UTF-8 text") from None
    passphrase = text.strip()
    if not passphrase:
        raise KeyFileError(f"key file {p}: empty passphrase")
    return key_from_passphrase(passphrase)


def write_key_file(path: str | os.PathLike[str], passphrase: str, overwrite: bool = False) -> bytes:
    """Write ``passphrase`` and a newline to ``path`` with mode 0600; return its key.

    The passphrase must be non-empty without surrounding whitespace (so that
    :func:`load_key_file` reads it back unchanged). An existing file is an error
    (``FileExistsError``) unless ``overwrite``.
    """
    if not isinstance(passphrase, str) or not passphrase or passphrase != passphrase.strip():
        raise ValueError("passphrase must be non-empty and have no leading/trailing whitespace")
    key = key_from_passphrase(passphrase)
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL)
    fd = os.open(Path(path), flags | getattr(os, "O_NOFOLLOW", 0), 0o600)
    with os.fdopen(fd, "wb") as f:
        os.fchmod(f.fileno(), 0o600)  # O_CREAT's mode is masked by umask and ignored for an existing file
        f.write((passphrase + "\n").encode("utf-8"))
    return key
