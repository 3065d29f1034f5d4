"""The EKF origin of an older log: the first GPS_GLOBAL_ORIGIN in ``telemetry.tlog``.

Logs written before ``flight.mcap`` existed hold positions in NED only; ``rmpf-link replay``
needs the origin to serve WGS84 fixes. The tlog (docs/flight-log.md) is, per packet, an 8-byte
big-endian UNIX timestamp in microseconds, then the raw MAVLink v1 or v2 frame. Only this one
message is read, so it is decoded here, frame by frame with its checksum checked
(X.25 / CRC-16-MCRF4XX seeded with the message's CRC_EXTRA), rather than pulling the MAVLink
stack (kept to ``rmpf_link.mavlink``) into the viewer. GPS_GLOBAL_ORIGIN (id 49): int32
latitude and longitude (1e-7 deg), int32 altitude (mm, AMSL), then the extension time_usec.
"""

from __future__ import annotations

import struct
from pathlib import Path

from rmpf_link.model.geodesy import GeoOrigin

GPS_GLOBAL_ORIGIN_ID = 49
GPS_GLOBAL_ORIGIN_CRC_EXTRA = 39
_STAMP = 8
_V1, _V2 = 0xFE, 0xFD


def x25_crc(data: bytes, crc: int = 0xFFFF) -> int:
    """MAVLink's checksum (CRC-16/MCRF4XX) of ``data`` from ``crc``."""
    for b in data:
        tmp = b ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def origin_from_tlog(path: Path) -> GeoOrigin | None:
    """The first GPS_GLOBAL_ORIGIN with a valid checksum in a tlog; None if there is none."""
    data = path.read_bytes()
    i = 0
    while i + _STAMP + 8 <= len(data):
        start = i + _STAMP
        magic, length = data[start], data[start + 1]
        if magic == _V2:
            header, signed = 10, 13 if data[start + 2] & 0x01 else 0
            msgid = data[start + 7] | data[start + 8] << 8 | data[start + 9] << 16
        elif magic == _V1:
            header, signed = 6, 0
            msgid = data[start + 5]
        else:
            return None  # not a tlog packet boundary: the file is not what it should be
        end = start + header + length + 2
        if end + signed > len(data):
            return None  # a torn last packet
        if msgid == GPS_GLOBAL_ORIGIN_ID:
            crc = x25_crc(data[start + 1 : start + header + length])
            crc = x25_crc(bytes([GPS_GLOBAL_ORIGIN_CRC_EXTRA]), crc)
            if crc == struct.unpack_from("<H", data, start + header + length)[0]:
                payload = data[start + header : start + header + length].ljust(20, b"\x00")
                lat, lon, alt = struct.unpack_from("<iii", payload)
                try:
                    return GeoOrigin(lat * 1e-7, lon * 1e-7, alt * 1e-3)
                except ValueError:
                    pass  # off the globe: look for another
        i = end + signed
    return None
