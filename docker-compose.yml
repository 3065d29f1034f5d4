# The SITL stack of `rmpf-link demo --via-router`, one container per process:
#   router  - Zenoh router (`rmpf-link router`); the target and the daemon are its clients
#   target  - the target simulator, publishing its pose through the router
#   vehicle - the SITL boat speaking MAVLink 2 to the daemon over UDP (the daemon binds)
#   daemon  - the guidance daemon; its health is the image's HEALTHCHECK (`rmpf-link health`)
# Run: docker compose up --build   (stop: docker compose down; logs stay in the rmpf-logs volume)
# Team: docker compose --profile team up --build  adds three coordinated boats (team-*, docs/team.md)
# Config: ./config is mounted read-only at /config; config/boat.yaml is the demo's configuration
# (the paper's values, with the minimum forward speed a boat needs to turn).
# See docs/deployment.md for multi-host fleets and real vehicles.
name: rmpf-link

x-rmpf: &rmpf
  image: rmpf-link:0.1.0
  build: .
  init: true  # tini as PID 1: forwards SIGTERM (every process exits 0 on it) and reaps children
  cap_drop: [ALL]
  security_opt: ["no-new-privileges:true"]
  stop_grace_period: 15s
  healthcheck:
    disable: true  # the image's HEALTHCHECK is the daemon's; only the daemon service re-enables it

services:
  router:
    <<: *rmpf
    command: ["rmpf-link", "router", "--listen", "tcp/0.0.0.0:7447"]
    ports:
      - "7447:7447/tcp"  # clients on other hosts connect to zenoh+client://tcp/<this host>:7447
    restart: unless-stopped

  target:
    <<: *rmpf
    command: ["rmpf-sim", "target", "--config", "/config/boat.yaml",
              "--target", "zenoh+client://tcp/router:7447",
              "--truth", "/var/log/rmpf/target_truth.jsonl"]
    volumes:
      - ./config:/config:ro
      - rmpf-logs:/var/log/rmpf
    depends_on: [router]

  daemon:
    <<: *rmpf
    command: ["rmpf-link", "run", "--config", "/config/boat.yaml",
              "--mavlink", "udpin:0.0.0.0:14551",
              "--target", "zenoh+client://tcp/router:7447",
              "--log", "/var/log/rmpf", "--auto-engage"]
    volumes:
      - ./config:/config:ro
      - rmpf-logs:/var/log/rmpf
    depends_on: [router]
    healthcheck:
      test: ["CMD", "rmpf-link", "health", "--log", "/var/log/rmpf"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 30s

  vehicle:
    <<: *rmpf
    # udpout: the vehicle sends to the daemon's service name; the daemon's udpin replies to
    # the address it hears from. Started after the daemon so that name resolves.
    command: ["rmpf-sim", "vehicle", "--config", "/config/boat.yaml",
              "--mavlink", "udpout:daemon:14551",
              "--truth", "/var/log/rmpf/vehicle_truth.jsonl"]
    volumes:
      - ./config:/config:ro
      - rmpf-logs:/var/log/rmpf
    depends_on: [daemon]

  # --- profile `team` (docker compose --profile team up): three boats on one path around the
  # team's own target, coordinating through the same router (docs/team.md); config/team-I.yaml
  team-target:
    <<: *rmpf
    profiles: [team]
    command: ["rmpf-sim", "target", "--config", "/config/team-0.yaml",
              "--truth", "/var/log/rmpf/team/target_truth.jsonl"]
    volumes:
      - ./config:/config:ro
      - rmpf-logs:/var/log/rmpf
    depends_on: [router]

  team-daemon-0: &team-daemon
    <<: *rmpf
    profiles: [team]
    command: ["rmpf-link", "run", "--config", "/config/team-0.yaml", "--mavlink", "udpin:0.0.0.0:14551",
              "--log", "/var/log/rmpf/team/member-0", "--auto-engage"]
    volumes:
      - ./config:/config:ro
      - rmpf-logs:/var/log/rmpf
    depends_on: [router]
    healthcheck:
      test: ["CMD", "rmpf-link", "health", "--log", "/var/log/rmpf/team/member-0"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 30s

  team-daemon-1:
    <<: *team-daemon
    command: ["rmpf-link", "run", "--config", "/config/team-1.yaml", "--mavlink", "udpin:0.0.0.0:14551",
              "--log", "/var/log/rmpf/team/member-1", "--auto-engage"]
    healthcheck:
      test: ["CMD", "rmpf-link", "health", "--log", "/var/log/rmpf/team/member-1"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 30s

  team-daemon-2:
    <<: *team-daemon
    command: ["rmpf-link", "run", "--config", "/config/team-2.yaml", "--mavlink", "udpin:0.0.0.0:14551",
              "--log", "/var/log/rmpf/team/member-2", "--auto-engage"]
    healthcheck:
      test: ["CMD", "rmpf-link", "health", "--log", "/var/log/rmpf/team/member-2"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 30s

  team-vehicle-0: &team-vehicle
    <<: *rmpf
    profiles: [team]
    command: ["rmpf-sim", "vehicle", "--config", "/config/team-0.yaml", "--mavlink", "udpout:team-daemon-0:14551",
              "--truth", "/var/log/rmpf/team/member-0/vehicle_truth.jsonl"]
    volumes:
      - ./config:/config:ro
      - rmpf-logs:/var/log/rmpf
    depends_on: [team-daemon-0]

  team-vehicle-1:
    <<: *team-vehicle
    command: ["rmpf-sim", "vehicle", "--config", "/config/team-1.yaml", "--mavlink", "udpout:team-daemon-1:14551",
              "--truth", "/var/log/rmpf/team/member-1/vehicle_truth.jsonl"]
    depends_on: [team-daemon-1]

  team-vehicle-2:
    <<: *team-vehicle
    command: ["rmpf-sim", "vehicle", "--config", "/config/team-2.yaml", "--mavlink", "udpout:team-daemon-2:14551",
              "--truth", "/var/log/rmpf/team/member-2/vehicle_truth.jsonl"]
    depends_on: [team-daemon-2]

volumes:
  rmpf-logs: {}  # flight.jsonl, telemetry.tlog, status.json, summary.json; target_truth.jsonl, vehicle_truth.jsonl
