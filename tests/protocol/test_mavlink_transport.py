"""The daemon's MAVLink transport over real loopback sockets (ports bound at run time): UDP and TCP."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.links.mavlink_transport import PymavlinkTransport
from rmpf_link.links.ports import free_port, free_tcp_port
from tests.helpers.procs import wait_for

N = 300


def _attitude(i: int) -> mav.MAVLink_attitude_message:
    return mav.MAVLink_attitude_message(i, 0.01 * i, -0.02 * i, 0.5, 0.0, 0.0, 0.1)


def _receive_all(rx: PymavlinkTransport, n: int) -> list[tuple[mav.MAVLink_message, bytes]]:
    got: list[tuple[mav.MAVLink_message, bytes]] = []

    def enough() -> bool:
        got.extend(rx.recv())
        return len(got) >= n

    wait_for(enough, 4.0, poll_s=0.01)
    return got


@pytest.mark.parametrize("kind", ["udp", "tcp"])
def test_every_frame_arrives_once_in_order_with_its_raw_bytes(kind):
    if kind == "udp":
        port = free_port()
        rx = PymavlinkTransport(f"udpin:127.0.0.1:{port}", 1, 191)
        tx = PymavlinkTransport(f"udpout:127.0.0.1:{port}", 1, 1)
    else:
        port = free_tcp_port()
        rx = PymavlinkTransport(f"tcpin:127.0.0.1:{port}", 1, 191)
        tx = PymavlinkTransport(f"tcp:127.0.0.1:{port}", 1, 1)
    try:
        sent, got = [], []
        for i in range(N):
            sent.append(tx.send(_attitude(i)))
            if kind == "udp":
                got.extend(rx.recv())  # read as we go: a datagram socket's buffer is small
        got.extend(_receive_all(rx, N - len(got)))
        assert [m.time_boot_ms for m, _ in got] == list(range(N))
        assert [raw for _, raw in got] == sent  # TCP splits and joins frames: the parser reassembles them
        assert rx.rejected == 0
        # the reply reaches the sender (udpin learned its peer from what it read)
        rx.send(mav.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3))
        back = _receive_all(tx, 1)
        assert [m.get_type() for m, _ in back] == ["HEARTBEAT"]
    finally:
        tx.close()
        rx.close()


def test_frames_failing_the_signature_are_counted_not_returned():
    port = free_port()
    key, wrong = b"k" * 32, b"w" * 32
    rx = PymavlinkTransport(f"udpin:127.0.0.1:{port}", 1, 191, signing_key=key, signing_unix_s=1.8e9)
    good = PymavlinkTransport(f"udpout:127.0.0.1:{port}", 1, 1, signing_key=key, signing_unix_s=1.8e9)
    bad = PymavlinkTransport(f"udpout:127.0.0.1:{port}", 1, 1, signing_key=wrong, signing_unix_s=1.8e9 + 1)
    try:
        for i in range(5):
            bad.send(_attitude(100 + i))
            good.send(_attitude(i))
        got = _receive_all(rx, 5)
        assert [m.time_boot_ms for m, _ in got] == list(range(5))
        assert rx.rejected == 5
    finally:
        for t in (rx, good, bad):
            t.close()


def test_frames_the_reader_does_not_read_come_back_raw_and_checked_the_rest_decoded():
    """``decode=(1, ids)``: system 1's frames of other ids are (None, raw) after the CRC check; all else as before."""
    from rmpf_link.mavlink.autopilot_client import MESSAGES_READ

    port = free_port()
    rx = PymavlinkTransport(f"udpin:127.0.0.1:{port}", 1, 191, decode=(1, MESSAGES_READ))
    autopilot = PymavlinkTransport(f"udpout:127.0.0.1:{port}", 1, 1)
    other = PymavlinkTransport(f"udpout:127.0.0.1:{port}", 7, 1)
    gpi = mav.MAVLink_global_position_int_message(5, 411850000, -87040000, 0, 0, 0, 0, 0, 0)
    unknown = bytes.fromhex("fd0100000101" "01" "393000" "00" "0000")  # msg id 12345: no CRC_EXTRA known
    try:
        sent = [autopilot.send(_attitude(1)), autopilot.send(gpi), other.send(gpi)]
        corrupt = bytearray(gpi.pack(autopilot.conn.mav))  # packed, not sent
        corrupt[12] ^= 0xFF  # a payload byte: the CRC no longer matches
        raw_tx = autopilot.conn.port  # the same socket, so udpin sees the same peer
        raw_tx.sendto(bytes(corrupt), ("127.0.0.1", port))
        raw_tx.sendto(unknown, ("127.0.0.1", port))
        sent.append(autopilot.send(_attitude(2)))
        got = _receive_all(rx, 5)
        kinds = [None if m is None else (m.get_type(), m.get_srcSystem()) for m, _ in got]
        assert kinds == [("ATTITUDE", 1), None, ("GLOBAL_POSITION_INT", 7), None, ("ATTITUDE", 1)]
        assert [raw for _, raw in got] == sent[:3] + [unknown, sent[3]]  # the corrupt frame dropped, as pymavlink drops it
        assert mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT not in MESSAGES_READ and mav.MAVLINK_MSG_ID_ATTITUDE in MESSAGES_READ
    finally:
        for t in (rx, autopilot, other):
            t.close()


def test_a_whole_frame_datagram_decodes_to_what_the_parser_gives_and_unsigned_ones_are_rejected_under_signing():
    port, signed_port = free_port(), free_port()
    rx = PymavlinkTransport(f"udpin:127.0.0.1:{port}", 1, 191)
    signing_rx = PymavlinkTransport(f"udpin:127.0.0.1:{signed_port}", 1, 191, signing_key=b"k" * 32, signing_unix_s=1.8e9)
    tx = PymavlinkTransport(f"udpout:127.0.0.1:{port}", 1, 1)
    unsigned = PymavlinkTransport(f"udpout:127.0.0.1:{signed_port}", 1, 1)
    msgs = [
        mav.MAVLink_heartbeat_message(mav.MAV_TYPE_SURFACE_BOAT, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 129, 15, 4, 3),
        _attitude(7),
        mav.MAVLink_statustext_message(mav.MAV_SEVERITY_WARNING, b"EKF variance", 3, 1),
        mav.MAVLink_param_value_message(b"FS_PILOT_INPUT", 1.0, 9, 500, 17),
        mav.MAVLink_local_position_ned_message(10, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # zeros: a truncated payload
    ]
    try:
        sent = [tx.send(m) for m in msgs]
        got = _receive_all(rx, len(msgs))
        parser = mav.MAVLink(None, 1, 191)
        parser.robust_parsing = True
        want = [parser.parse_buffer(raw)[0] for raw in sent]
        assert [raw for _, raw in got] == sent
        for (m, _), w in zip(got, want):
            assert type(m) is type(w) and m.to_dict() == w.to_dict()
            assert vars(m.get_header()) == vars(w.get_header()) and m.get_msgbuf() == w.get_msgbuf() and m._signed is w._signed
        for m in msgs[:3]:
            unsigned.send(m)
        wait_for(lambda: signing_rx.recv() == [] and signing_rx.rejected == 3, 4.0, poll_s=0.01)
    finally:
        for t in (rx, signing_rx, tx, unsigned):
            t.close()
