"""Key files: permissions, passphrase parsing, key = SHA-256(passphrase), secrets kept out of errors."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

from rmpf_link.codec.keys import KeyFileError, key_from_passphrase, load_key_file, write_key_file

PASSPHRASE = "s3cret-passphrase"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()


def make(path: Path, content: bytes, mode: int) -> Path:
    path.write_bytes(content)
    os.chmod(path, mode)
    return path


def test_key_is_sha256_of_passphrase() -> None:
    assert key_from_passphrase(PASSPHRASE) == KEY
    assert len(KEY) == 32
    assert key_from_passphrase("pässwört") == hashlib.sha256("pässwört".encode("utf-8")).digest()


def test_empty_passphrase_refused() -> None:
    with pytest.raises(ValueError):
        key_from_passphrase("")


@pytest.mark.parametrize("mode", [0o600, 0o400])
def test_private_file_accepted(tmp_path: Path, mode: int) -> None:
    f = make(tmp_path / "k", PASSPHRASE.encode() + b"\n", mode)
    assert load_key_file(f) == KEY
    assert load_key_file(str(f)) == KEY


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604, 0o660, 0o602, 0o620, 0o601])
def test_permissive_file_refused_with_fix(tmp_path: Path, mode: int) -> None:
    f = make(tmp_path / "k", PASSPHRASE.encode(), mode)
    with pytest.raises(KeyFileError) as info:
        load_key_file(f)
    message = str(info.value)
    assert str(f) in message
    assert f"{mode:04o}" in message
    assert f"chmod 600 {f}" in message
    assert PASSPHRASE not in message


@pytest.mark.parametrize(
    "content",
    [PASSPHRASE.encode(), PASSPHRASE.encode() + b"\n", PASSPHRASE.encode() + b"\r\n", b"  " + PASSPHRASE.encode() + b" \n\n"],
)
def test_surrounding_whitespace_stripped(tmp_path: Path, content: bytes) -> None:
    assert load_key_file(make(tmp_path / "k", content, 0o600)) == KEY


def test_inner_whitespace_kept(tmp_path: Path) -> None:
    f = make(tmp_path / "k", b"two words\n", 0o600)
    assert load_key_file(f) == hashlib.sha256(b"two words").digest()


@pytest.mark.parametrize("content", [b"", b"\n", b"   \n\t\n"])
def test_empty_file_refused(tmp_path: Path, content: bytes) -> None:
    f = make(tmp_path / "k", content, 0o600)
    with pytest.raises(KeyFileError, match="empty passphrase") as info:
        load_key_file(f)
    assert str(f) in str(info.value)


def test_missing_file_refused(tmp_path: Path) -> None:
    with pytest.raises(KeyFileError, match="not found") as info:
        load_key_file(tmp_path / "nope")
    assert "nope" in str(info.value)


def test_directory_refused(tmp_path: Path) -> None:
    d = tmp_path / "dir"
    d.mkdir(mode=0o700)
    with pytest.raises(KeyFileError, match="not a regular file"):
        load_key_file(d)


def test_oversized_file_refused(tmp_path: Path) -> None:
    f = make(tmp_path / "k", b"x" * 5000, 0o600)
    with pytest.raises(KeyFileError, match="larger than"):
        load_key_file(f)


def test_non_utf8_refused_without_leaking(tmp_path: Path) -> None:
    f = make(tmp_path / "k", b"abc\xff\xfedef", 0o600)
    with pytest.raises(KeyFileError, match="UTF-8") as info:
        load_key_file(f)
    assert "abc" not in str(info.value)


def test_write_key_file_round_trip_and_mode(tmp_path: Path) -> None:
    old_umask = os.umask(0)  # the file must still be 0600
    try:
        f = tmp_path / "new.key"
        assert write_key_file(f, PASSPHRASE) == KEY
    finally:
        os.umask(old_umask)
    assert (f.stat().st_mode & 0o777) == 0o600
    assert f.read_bytes() == PASSPHRASE.encode() + b"\n"
    assert load_key_file(f) == KEY


def test_write_key_file_refuses_overwrite_unless_asked(tmp_path: Path) -> None:
    f = make(tmp_path / "k", b"old", 0o644)
    with pytest.raises(FileExistsError):
        write_key_file(f, PASSPHRASE)
    assert f.read_bytes() == b"old"
    write_key_file(f, PASSPHRASE, overwrite=True)
    assert (f.stat().st_mode & 0o777) == 0o600
    assert load_key_file(f) == KEY


@pytest.mark.parametrize("bad", ["", " zq7secret", "zq7secret ", "zq7secret\n"])
def test_write_key_file_refuses_unloadable_passphrase(tmp_path: Path, bad: str) -> None:
    with pytest.raises(ValueError) as info:
        write_key_file(tmp_path / "k", bad)
    assert not (tmp_path / "k").exists()
    if bad.strip():
        assert bad.strip() not in str(info.value)
