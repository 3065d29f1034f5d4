"""Marine feed decoding (issue 14): one AIS type 1 sentence to a target sample, and an NMEA GPS epoch.

``ais_decode_us_p50``: :meth:`rmpf_link.codec.marine.MarineFeed.payload` of one ``!AIVDM`` type 1
line (checksum, pyais decoding, "not available" values, report time, velocity) into a
:class:`~rmpf_link.codec.marine.ReportedSample`; each call timed alone over a cycle of
pre-encoded sentences of different positions and seconds. Beside it: the RMC + VTG + HDT lines of
one GPS epoch, the cost of pyais's own decode of the same sentence (the floor of the first), and
how many random lines a second an AIS feed rejects (the issue's "10 000 random lines a second").
"""

from __future__ import annotations

import math
import time

import numpy as np
from pyais import encode_dict
from pyais.messages import NMEAMessage

from bench.common import Figures, summary, time_calls_us
from rmpf_link.codec.marine import MarineFeed

MMSI = 244123456
T0 = 1_800_000_000.0


def _sentences(n: int) -> list[bytes]:
    out = []
    for k in range(n):
        fields = {"type": 1, "mmsi": MMSI, "lat": 41.185 + 1e-4 * math.sin(k), "lon": -8.704 + 1e-4 * math.cos(k),
                  "speed": 2.0 + 0.1 * (k % 7), "course": (37.0 * k) % 360, "heading": (41 * k) % 360, "turn": (k % 11) - 5,
                  "second": k % 60}  # fmt: skip
        out.append(encode_dict(fields)[0].encode() + b"\r\n")
    return out


def run(quick: bool) -> Figures:
    n = 2000 if quick else 20000
    lines = _sentences(256)
    feed = MarineFeed("ais", MMSI)
    i = [0]

    def one() -> None:
        k = i[0] = (i[0] + 1) % len(lines)
        (sample,) = feed.payload(lines[k], T0 + k, None)
        assert sample.source_id == MMSI

    def pyais_only() -> None:
        k = i[0] = (i[0] + 1) % len(lines)
        NMEAMessage.from_bytes(lines[k].strip()).decode()

    ais = summary(time_calls_us(one, n))
    floor = summary(time_calls_us(pyais_only, n))
    gps = MarineFeed("nmea")
    epoch = (b"$HEHDT,274.07,T*19\r\n$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A\r\n"
             b"$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48\r\n")  # fmt: skip
    j = [0]

    def gps_epoch() -> None:
        j[0] += 1
        gps.payload(epoch, 764426119.0 + 0.1, None)

    nmea = summary(time_calls_us(gps_epoch, n // 4))
    return Figures(
        {"ais_decode_us_p50": ais["p50"]},
        {"ais_decode_detail": {"ais_type1_to_sample_us": ais, "pyais_decode_only_us": floor, "nmea_gps_epoch_3_lines_us": nmea,
                               "random_lines_per_s": _flood(10_000)}},  # fmt: skip
    )


def _flood(n: int) -> float:
    """Random lines (half of them ``!AIVDM,`` + noise, half raw bytes) an AIS feed rejects per second."""
    rng = np.random.default_rng(0)
    alphabet = np.frombuffer(b"!$,*0123456789ABCDEFabcdef`@:;<=>?", dtype=np.uint8)
    lines = [b"!AIVDM,1,1,,A," + bytes(rng.choice(alphabet, size=int(rng.integers(0, 60)))) + b",0*00" for _ in range(n // 2)]
    lines += [bytes(rng.integers(1, 256, size=int(rng.integers(0, 80)), dtype=np.uint8)).replace(b"\n", b" ") for _ in range(n // 2)]
    data = b"\r\n".join(lines)
    feed = MarineFeed("ais", MMSI)
    t0 = time.perf_counter()
    feed.payload(data, T0, None)
    return round(n / (time.perf_counter() - t0))
