"""Messages the companion builds for the ground station and its own log lines, pure (no client state).

STATUSTEXT is at most 50 bytes a message; a longer text goes as MAVLink 2 chunks (``id``,
``chunk_seq``), so a ground station reassembles the whole reason instead of showing its first 50 bytes.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mav

STATUSTEXT_BYTES = 50


def statustext_messages(text: str, severity: int, chunk_id: int) -> list[mav.MAVLink_statustext_message]:
    """STATUSTEXT for ``text``: one message up to 50 bytes, else chunks with the non-zero ``chunk_id``.

    The chunks count ``chunk_seq`` from 0; the last is shorter than 50 bytes (zero-padded: an empty
    one follows a text of a multiple of 50 bytes). ``chunk_id`` is used only when the text is chunked.
    """
    data = text.encode("utf-8")
    if len(data) <= STATUSTEXT_BYTES:
        return [mav.MAVLink_statustext_message(severity, data)]
    chunks = [data[i : i + STATUSTEXT_BYTES] for i in range(0, len(data), STATUSTEXT_BYTES)]
    if len(chunks[-1]) == STATUSTEXT_BYTES:
        chunks.append(b"")
    return [mav.MAVLink_statustext_message(severity, c, chunk_id, k) for k, c in enumerate(chunks)]


def describe_request(msg: mav.MAVLink_message) -> str:
    """A short name for a message the client built, for log lines: ``arm``, ``mode N`` or the message type."""
    if msg.get_type() == "COMMAND_LONG":
        if msg.command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            return "arm"
        if msg.command == mav.MAV_CMD_DO_SET_MODE:
            return f"mode {int(msg.param2)}"
    return msg.get_type()


def c_string(raw: object) -> str:
    """A MAVLink char field as text: up to its first NUL (pymavlink gives bytes or str)."""
    if isinstance(raw, bytes):
        return raw.split(b"\0", 1)[0].decode("utf-8", "replace")
    return str(raw).split("\0", 1)[0]
