# A rudder-steered boat (the SITL's default plant, or a real ArduPilot Rover in boat frame).
# The paper's limits, except a minimum forward speed while engaged: a boat cannot turn
# without way on. With speed_min_m_s = 0 the law can ask for "stop and turn" and the boat
# stalls (in lockstep the error then grows without bound); the SITL boat's rudder has full
# authority at 1 m/s, and at 0.3 m/s it still falls 4-9 m off the path on the slow side of
# the relative circle, at 0.6 m/s it stays within 1.1 m (RMS 0.42 m). Used by `rmpf-link demo`
# and the compose stack.
controller:
  limits:
    speed_min_m_s: 0.6
