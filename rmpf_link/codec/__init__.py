"""Sans-IO codecs: the target sample wire format and shared-secret key derivation."""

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
