"""safety: the rules that decide whether the daemon may stream, and what it tells the pilot.

``states`` is the engagement state machine (DISCONNECTED, STANDBY, ENGAGED, TARGET_LOST,
HOLDING): inputs in, the state and the reason for it out (docs/safety.md). ``envelope`` holds
the limits around the law's command: the range envelope (its violation holds), the minimum
stand-off (steer away from the target) and the engage ramp. Pure: no clock, no I/O, so every
rule is a unit test; ``states`` imports only the standard library, ``envelope`` numpy, the
model's geometry and the control room's actuation rules. The guidance tick
(:mod:`rmpf_link.guidance`) feeds them and applies their answers.
"""
