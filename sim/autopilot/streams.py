"""The telemetry streams every MAVLink dialect schedules alike: each message on its own interval.

SET_MESSAGE_INTERVAL (511; 0 the default rate, < 0 off), REQUEST_DATA_STREAM (by MAVLink's stream
groups) and the default rates of the configuration set a stream's interval (at most
``MAX_STREAM_RATE_HZ``); a stream is sent when due, the next one an interval later, with no
catch-up bursts after a late call. MAV_CMD_REQUEST_MESSAGE (512) sends one message now.
"""

from __future__ import annotations

import math
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mav

from sim.autopilot.messages import DATA_STREAMS, MAX_STREAM_RATE_HZ, REQUESTABLE, STREAMABLE, Msg
from sim.autopilot.state import NavState

TIME_EPS_S = 1e-9  # streams due within this are sent now (times on a dt grid are inexact)


class StreamSchedule:
    """The streams' intervals and due times, and the message builders of its subclass (annotated below)."""

    extra_streams: frozenset[int]
    _interval_s: dict[int, float]
    _next_s: dict[int, float]
    _next_min_s: float
    _default_rate_hz: dict[int, float]
    _builders: dict[int, Callable[[float, NavState], Msg | None]]

    @property
    def next_telemetry_s(self) -> float:
        """When the next stream is due (within ``TIME_EPS_S``)."""
        return self._next_min_s - TIME_EPS_S

    def telemetry(self, t_s: float, nav: NavState) -> list[Msg]:
        """The streamed messages due at ``t_s`` (each stream on its own schedule, no catch-up bursts)."""
        out: list[Msg] = []
        nxt = self._next_s
        t_due = t_s + TIME_EPS_S
        for msg_id, due in nxt.items():
            if due <= t_due:
                m = self._builders[msg_id](t_s, nav)
                if m is not None:
                    out.append(m)
                due += self._interval_s[msg_id]
                nxt[msg_id] = due if due > t_due else t_s + self._interval_s[msg_id]
        self._next_min_s = min(nxt.values(), default=math.inf)
        return out

    def message_interval_s(self, msg_id: int) -> float:
        """The stream interval of a message, 0 if not streamed."""
        return self._interval_s.get(msg_id, 0.0)

    def _set_rate(self, msg_id: int, rate_hz: float, t_s: float) -> None:
        if rate_hz > 0.0:
            iv = 1.0 / min(rate_hz, MAX_STREAM_RATE_HZ)
            self._interval_s[msg_id] = iv
            self._next_s[msg_id] = min(self._next_s.get(msg_id, t_s), t_s + iv)
        else:
            self._interval_s.pop(msg_id, None)
            self._next_s.pop(msg_id, None)
        self._next_min_s = min(self._next_s.values(), default=math.inf)

    def _streamable(self, msg_id: int) -> bool:
        return msg_id in STREAMABLE or msg_id in self.extra_streams

    def _set_message_interval(self, msg_id: int, interval_us: float, t_s: float) -> int:
        if not self._streamable(msg_id):
            return mav.MAV_RESULT_DENIED
        if interval_us == 0.0:  # default rate
            self._set_rate(msg_id, self._default_rate_hz.get(msg_id, 0.0), t_s)
        elif interval_us < 0.0:  # disable
            self._set_rate(msg_id, 0.0, t_s)
        else:
            self._set_rate(msg_id, 1e6 / interval_us, t_s)
        return mav.MAV_RESULT_ACCEPTED

    def _request_data_stream(self, stream_id: int, rate_hz: int, start_stop: int, t_s: float) -> None:
        groups = DATA_STREAMS.values() if stream_id == mav.MAV_DATA_STREAM_ALL else [DATA_STREAMS.get(stream_id, ())]
        rate = float(rate_hz) if start_stop else 0.0
        for group in groups:
            for msg_id in group:
                if self._streamable(msg_id):
                    self._set_rate(msg_id, rate, t_s)

    def _request_message(self, msg_id: int, t_s: float, nav: NavState) -> tuple[int, list[Msg]]:
        if msg_id not in REQUESTABLE and msg_id not in self.extra_streams:
            return mav.MAV_RESULT_DENIED, []
        m = self._builders[msg_id](t_s, nav)
        if m is None:  # e.g. home or origin not set yet
            return mav.MAV_RESULT_FAILED, []
        return mav.MAV_RESULT_ACCEPTED, [m]
