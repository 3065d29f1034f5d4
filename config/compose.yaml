# Configuration for docker-compose.yml (services router, target, vehicle, daemon; mounted read-only at /config).
# Only what differs from the built-in defaults (config/default.yaml, the paper's values) is set here.
# The link URIs below are the ones the compose commands also pass on the command line
# (--target, --mavlink): service names are host names on the compose network.
target_link:
  uri: zenoh+client://tcp/router:7447  # both the target simulator and the daemon are clients of the router
autopilot_link:
  uri: udpin:0.0.0.0:14551  # the daemon binds; the vehicle (SITL or a real autopilot) sends here
daemon:
  log_dir: /var/log/rmpf  # status.json here is what the image's HEALTHCHECK reads
vehicle_sim:
  mavlink_uri: udpout:daemon:14551  # the SITL vehicle sends to the daemon's service name
