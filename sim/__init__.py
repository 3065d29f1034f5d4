"""The bundled software-in-the-loop world: plants, an ArduPilot/PX4-like MAVLink vehicle,
a target simulator with a lossy link, and an in-process lockstep harness."""
