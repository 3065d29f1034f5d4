# A tuned profile for a rudder-steered boat (the SITL's default plant, or a real ArduPilot Rover in
# boat frame): the defaults plus a minimum forward speed while engaged, so the boat keeps a steady
# way on around the whole relative circle. Nothing depends on it to avoid a stall: with the
# defaults the daemon identifies the boat as `rudder` and its law never asks for a turn without
# way on (docs/actuation.md). Used by `rmpf-link demo` and the compose stack.
controller:
  limits:
    speed_min_m_s: 0.6
