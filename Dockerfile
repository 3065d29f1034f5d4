# rmpf-link: the guidance daemon, the Zenoh router and the bundled simulators in one image.
#   docker build -t rmpf-link:0.1.0 .
#   docker compose up --build          (the SITL stack of docker-compose.yml; see docs/deployment.md)
# Only pyproject.toml, README.md, rmpf_link/, sim/ and config/ reach the build context (.dockerignore).

# ---- build: a wheel of the package from the build context (no source tree in the final image)
FROM python:3.11-slim AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /src
COPY pyproject.toml README.md ./
COPY rmpf_link/ rmpf_link/
COPY sim/ sim/
RUN pip wheel --no-deps --wheel-dir /wheels .

# ---- runtime
FROM python:3.11-slim
ENV PYTHONUNBUFFERED=1 PYTHONDONTWRITEBYTECODE=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
RUN groupadd --system --gid 10001 rmpf \
    && useradd --system --uid 10001 --gid rmpf --create-home --home-dir /home/rmpf --shell /usr/sbin/nologin rmpf \
    && install -d -o rmpf -g rmpf -m 0755 /var/log/rmpf
COPY --from=build /wheels /tmp/wheels
RUN pip install /tmp/wheels/*.whl && rm -rf /tmp/wheels
# Configurations (compose mounts ./config over this read-only, so edits need no rebuild)
COPY config/ /config/
USER rmpf
WORKDIR /home/rmpf
# 7447/tcp: `rmpf-link router`; 14551/udp: the daemon's MAVLink (udpin) port
EXPOSE 7447/tcp 14551/udp
# Healthy while the daemon rewrites /var/log/rmpf/status.json and hears the autopilot's heartbeat
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
    CMD ["rmpf-link", "health", "--log", "/var/log/rmpf"]
# Default: the daemon with the paper's configuration, MAVLink on 14551/udp (it binds), the target
# through a Zenoh router named "router"; pass your own command for anything else (docs/deployment.md)
CMD ["rmpf-link", "run", "--mavlink", "udpin:0.0.0.0:14551", "--target", "zenoh+client://tcp/router:7447", "--log", "/var/log/rmpf"]
