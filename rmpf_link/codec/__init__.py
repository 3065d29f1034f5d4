"""codec: bytes and strings from the outside world to checked values, and back; no I/O.

``wire`` (the target sample wire format, version 1: docs/wire-format.md), ``keys`` (key files:
one passphrase, key = its SHA-256, as MAVProxy derives MAVLink signing keys) and ``target_uri``
(parsing the target URIs both sides are given). Decoders raise only typed errors and never
trust a field before checking it. The first stage of the pipeline and a leaf: it imports only
the standard library and numpy, nothing else of rmpf_link, no network library.
"""

from rmpf_link.codec.keys import KeyFileError, key_from_passphrase, load_key_file, write_key_file
from rmpf_link.codec.wire import (
    MAX_SAMPLE_BYTES,
    BadFlags,
    BadFrame,
    BadMagic,
    BadTag,
    BadVersion,
    DecodeError,
    NonFinite,
    OutOfRange,
    TargetSample,
    TrailingBytes,
    Truncated,
    cov_from_matrix,
    cov_to_matrix,
    decode_sample,
    encode_sample,
)

__all__ = [
    "MAX_SAMPLE_BYTES",
    "BadFlags",
    "BadFrame",
    "BadMagic",
    "BadTag",
    "BadVersion",
    "DecodeError",
    "KeyFileError",
    "NonFinite",
    "OutOfRange",
    "TargetSample",
    "TrailingBytes",
    "Truncated",
    "cov_from_matrix",
    "cov_to_matrix",
    "decode_sample",
    "encode_sample",
    "key_from_passphrase",
    "load_key_file",
    "write_key_file",
]
