"""The parameter protocol every MAVLink dialect answers alike, over a small table per dialect and plant.

PARAM_REQUEST_READ (by name or index) and PARAM_REQUEST_LIST answer with PARAM_VALUE;
PARAM_SET sets an existing parameter (its type kept) and echoes it; unknown names get no reply,
as ArduPilot. A dialect gives its table (``Autopilot._param_table``) and how a value travels
(ArduPilot casts it to a float; PX4 sends integers bytewise: :mod:`sim.autopilot.px4`).
SIM_GPS1_ENABLE, ArduPilot SITL's GPS switch, switches the emulated GPS.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mav

from sim.autopilot.ekf import Ekf
from sim.autopilot.messages import MessageBuilder, Msg

GPS_PARAM = "SIM_GPS1_ENABLE"  # ArduPilot SITL's GPS switch (0 off, 1 on)

# parameters: name -> (value, MAV_PARAM_TYPE), in the order PARAM_REQUEST_LIST sends them
ParamTable = dict[str, tuple[float, int]]
PARAM_INT8 = mav.MAV_PARAM_TYPE_INT8
PARAM_INT16 = mav.MAV_PARAM_TYPE_INT16
PARAM_INT32 = mav.MAV_PARAM_TYPE_INT32
PARAM_REAL32 = mav.MAV_PARAM_TYPE_REAL32


def ardupilot_ekf_params() -> ParamTable:
    """ArduPilot's EKF-check threshold (0 disables the check) and its SITL's GPS switch, as every ArduPilot dialect has them."""
    return {"FS_EKF_THRESH": (0.8, PARAM_REAL32), GPS_PARAM: (1.0, PARAM_INT8)}


class ParameterProtocol(MessageBuilder):
    """The parameter messages, over the table its subclass holds (annotated below)."""

    params: ParamTable
    _param_names: list[str]
    _param_index: dict[str, int]
    counters: dict[str, int]
    ekf: Ekf

    def _param_set(self, name: str, wire_value: float, t_s: float) -> list[Msg]:
        """PARAM_SET: an existing parameter takes the value (its type kept) and is echoed as PARAM_VALUE.

        An unknown name, or a value that is not finite, gets no reply (as ArduPilot: the sender
        times out and sees the value unchanged). SIM_GPS1_ENABLE switches the GPS at ``t_s``.
        """
        if name not in self.params or not math.isfinite(wire_value):
            return []
        _, param_type = self.params[name]
        value = self._param_from_wire(wire_value, param_type)
        self.params[name] = (value, param_type)
        self.counters["param_sets"] += 1
        if name == GPS_PARAM:
            self.ekf.set_gps(value != 0.0, t_s)
        return [self._param_value(self._param_index[name])]

    def set_gps(self, enabled: bool, t_s: float) -> None:
        """Switch the GPS off or on at ``t_s`` (the lockstep World's switch; SIM_GPS1_ENABLE follows)."""
        self.ekf.set_gps(enabled, t_s)
        if GPS_PARAM in self.params:
            self.params[GPS_PARAM] = (1.0 if enabled else 0.0, self.params[GPS_PARAM][1])

    def _param_wire_value(self, value: float, param_type: int) -> float:
        """PARAM_VALUE.param_value: ArduPilot casts every value to a float."""
        return value

    def _param_from_wire(self, wire_value: float, param_type: int) -> float:
        """The value a PARAM_SET carries (ArduPilot: a float cast; integers rounded)."""
        return wire_value if param_type == PARAM_REAL32 else float(round(wire_value))

    def _param_value(self, index: int) -> Msg:
        name = self._param_names[index]
        value, param_type = self.params[name]
        wire = self._param_wire_value(value, param_type)
        return self._stamp(mav.MAVLink_param_value_message(name.encode(), wire, param_type, len(self._param_names), index))
