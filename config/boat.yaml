# A rudder-steered boat (the SITL's default plant, or a real ArduPilot Rover in boat frame).
# The paper's limits, except a minimum forward speed while engaged: a boat cannot turn
# without way on, so with speed_min_m_s = 0 the law can ask for "stop and turn" and the
# boat stalls (seen in lockstep: the error grows without bound). Used by `rmpf-link demo`.
controller:
  limits:
    speed_min_m_s: 0.3
