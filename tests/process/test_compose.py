"""``docker-compose.yml``, ``Dockerfile`` and ``.dockerignore`` checked without a Docker engine.

Every service's command and every HEALTHCHECK is parsed by the real CLI parsers; every
``--config`` is followed through the volume mounts to a file under ``config/`` that loads; the
services' link addresses agree with each other and the commands are those of ``rmpf-link demo
--via-router`` (config/boat.yaml is the demo's configuration). Finally the
stack's commands run as local processes (service names and ``0.0.0.0`` -> 127.0.0.1, ports ->
free ones, container paths -> the mounted host paths) until the daemon is healthy and engaged.
"""

from __future__ import annotations

import argparse
import functools
import json
import re
import shlex
import signal
import socket
from pathlib import Path, PurePosixPath
from typing import Any

import pytest
import yaml

import rmpf_link.cli
import sim.cli
from rmpf_link.cli import main as rmpf_link_main
from rmpf_link.config import config_from_dict, load_config
from rmpf_link.cli.demo import DEMO_OVERRIDES
from rmpf_link.links.router import check_locator
from rmpf_link.codec.target_uri import parse_target_uri
from sim.mains.vehicle import parse_uri as parse_vehicle_uri
from tests.helpers.procs import ROOT, Proc, free_port, wait_for

COMPOSE = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
ALL_SERVICES: dict[str, dict[str, Any]] = COMPOSE["services"]
SERVICES = {n: s for n, s in ALL_SERVICES.items() if not s.get("profiles")}  # what `docker compose up` runs
TEAM = {n: s for n, s in ALL_SERVICES.items() if "team" in s.get("profiles", [])}  # --profile team adds these
PARSERS = {"rmpf-link": rmpf_link.cli.build_parser, "rmpf-sim": sim.cli.build_parser}
MODULES = {"rmpf-link": "rmpf_link.cli", "rmpf-sim": "sim.cli"}
SUBCOMMAND = {"router": "router", "target": "target", "vehicle": "vehicle", "daemon": "run"}


@functools.cache
def parser(program: str) -> argparse.ArgumentParser:
    return PARSERS[program]()


def parse(argv: list[str]) -> argparse.Namespace:
    """``argv`` (program first) through the real parser; a usage error fails the test."""
    assert argv and argv[0] in PARSERS, f"{argv!r}: not one of our CLIs {sorted(PARSERS)}"
    try:
        return parser(argv[0]).parse_args(argv[1:])
    except SystemExit as exc:
        pytest.fail(f"{shlex.join(argv)}: not a valid invocation (argparse exit {exc.code})")


def command(name: str) -> list[str]:
    cmd = ALL_SERVICES[name]["command"]
    assert isinstance(cmd, list) and all(isinstance(a, str) for a in cmd), f"{name}: command must be an exec-form list"
    return cmd


def args_of(name: str) -> argparse.Namespace:
    return parse(command(name))


def mounts(name: str) -> list[tuple[str, str, str]]:
    """(source, container path, mode) of a service's volumes (short syntax)."""
    out = []
    for spec in ALL_SERVICES[name].get("volumes", []):
        source, target, *mode = spec.split(":")
        out.append((source, target, mode[0] if mode else "rw"))
    return out


def host_path(name: str, container_path: str, named_root: Path | None = None) -> Path | None:
    """Where ``container_path`` of service ``name`` lives on the host: a bind mount relative to
    the compose file, or (with ``named_root``) a named volume as ``named_root/<volume>``."""
    p = PurePosixPath(container_path)
    for source, target, _ in mounts(name):
        if p == PurePosixPath(target) or PurePosixPath(target) in p.parents:
            rel = p.relative_to(target)
            if source.startswith((".", "/")):
                return (ROOT / source / rel).resolve()
            if named_root is not None:
                return named_root / source / rel
    return None


def dockerfile_instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) of the Dockerfile, continuation lines joined, comments dropped."""
    text = re.sub(r"\\\n", " ", (ROOT / "Dockerfile").read_text())
    out = []
    for line in text.splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            word, _, rest = line.partition(" ")
            out.append((word.upper(), rest.strip()))
    return out


def final_stage() -> list[tuple[str, str]]:
    ins = dockerfile_instructions()
    last_from = max(i for i, (w, _) in enumerate(ins) if w == "FROM")
    return ins[last_from:]


# ----------------------------------------------------------------------------- compose file


def test_the_four_services_share_one_image():
    assert set(SERVICES) == set(SUBCOMMAND)
    images = {s.get("image") for s in ALL_SERVICES.values()}
    assert len(images) == 1 and None not in images
    assert all(s.get("build") == "." for s in ALL_SERVICES.values())


def test_the_team_profile_is_three_coordinated_boats_through_the_router():
    """``--profile team``: a target of its own and three members, each its daemon and its vehicle (docs/team.md)."""
    members = sorted(n for n in TEAM if n.startswith("team-daemon-"))
    assert set(TEAM) == {"team-target", *members, *(m.replace("daemon", "vehicle") for m in members)}
    assert len(members) == 3
    port = check_locator(args_of("router").listen).rpartition(":")[2]
    default_key = load_config(host_path("daemon", args_of("daemon").config)).target_link.key_expr
    target = load_config(host_path("team-target", args_of("team-target").config))
    assert parse(command("team-target")).command == "target" and target.target_link.key_expr != default_key
    for i, name in enumerate(members):
        args = args_of(name)
        assert args.command == "run" and args.auto_engage and args.target is None
        cfg = load_config(host_path(name, args.config))
        assert (cfg.team.name, cfg.team.index, cfg.team.members) == (target.team.name, i, 3)
        for uri in (cfg.team.uri, cfg.target_link.uri):
            u = parse_target_uri(uri)
            assert u.kind == "zenoh+client" and u.locator == f"tcp/router:{port}", (name, uri)
        assert cfg.target_link.key_expr == target.target_link.key_expr and cfg.path == target.path
        scheme, host, mav_port = parse_vehicle_uri(args.autopilot)
        vehicle = name.replace("daemon", "vehicle")
        assert (scheme, host) == ("udpin", "0.0.0.0")
        assert parse_vehicle_uri(args_of(vehicle).autopilot) == ("udpout", name, mav_port)
        assert args_of(vehicle).config == args.config and TEAM[vehicle]["depends_on"] == [name]
        health = parse(TEAM[name]["healthcheck"]["test"][1:])
        assert health.command == "health" and health.log == args.log
    assert len({args_of(m).log for m in members}) == 3


@pytest.mark.parametrize("name", sorted(SUBCOMMAND))
def test_every_service_command_is_a_valid_invocation(name):
    args = args_of(name)
    assert args.command == SUBCOMMAND[name]


@pytest.mark.parametrize("name", sorted(SUBCOMMAND))
def test_every_config_path_is_a_mounted_file_under_config_that_loads(name):
    args = args_of(name)
    if name == "router":
        assert not hasattr(args, "config")
        return
    assert args.config, f"{name}: pass --config so the mounted configuration is the one used"
    path = host_path(name, args.config)
    assert path is not None, f"{name}: {args.config} is not under a bind mount"
    assert (ROOT / "config") in path.parents and path.is_file(), path
    load_config(path)
    modes = {target: mode for source, target, mode in mounts(name) if source == "./config"}
    assert modes == {"/config": "ro"}, f"{name}: ./config must be mounted read-only at /config"


def test_link_addresses_agree_between_services():
    listen = check_locator(args_of("router").listen)
    proto, _, address = listen.partition("/")
    host, _, port = address.rpartition(":")
    assert (proto, host) == ("tcp", "0.0.0.0")
    assert f"{port}:{port}/tcp" in SERVICES["router"]["ports"]
    # both Zenoh ends are clients of the router, by its service name
    for name in ("target", "daemon"):
        uri = parse_target_uri(args_of(name).target)
        assert uri.kind == "zenoh+client" and uri.locator == f"tcp/router:{port}", name
        assert "router" in SERVICES[name]["depends_on"]
    # MAVLink: the daemon binds (udpin); the vehicle sends to the daemon's service name
    scheme, bind_host, mav_port = parse_vehicle_uri(args_of("daemon").autopilot)
    assert (scheme, bind_host) == ("udpin", "0.0.0.0")
    assert parse_vehicle_uri(args_of("vehicle").autopilot) == ("udpout", "daemon", mav_port)
    assert "daemon" in SERVICES["vehicle"]["depends_on"]
    assert args_of("daemon").auto_engage


def test_services_run_the_demo_via_router_commands():
    """The same subcommands, flags and configuration as ``rmpf-link demo --via-router``."""
    flags = {
        "router": {"--listen"},
        "daemon": {"--config", "--mavlink", "--target", "--log", "--auto-engage"},
        "target": {"--config", "--target", "--truth"},
        "vehicle": {"--config", "--mavlink", "--truth"},
    }
    for name, expected in flags.items():
        assert {a for a in command(name) if a.startswith("--")} == expected, name
    # the demo's default configuration is config/boat.yaml's
    boat = load_config(host_path("daemon", args_of("daemon").config))
    assert boat == config_from_dict(DEMO_OVERRIDES)
    assert {args_of(n).config for n in ("target", "daemon", "vehicle")} == {args_of("daemon").config}
    # the truth files and the daemon's log share the log volume, named as the demo names them
    assert PurePosixPath(args_of("target").truth).name == "target_truth.jsonl"
    assert PurePosixPath(args_of("vehicle").truth).name == "vehicle_truth.jsonl"


def test_only_the_daemon_has_a_healthcheck_and_it_reads_the_daemon_log():
    for name in ("router", "target", "vehicle"):
        assert SERVICES[name]["healthcheck"] == {"disable": True}, name
    test = SERVICES["daemon"]["healthcheck"]["test"]
    assert test[0] == "CMD"
    health = parse(test[1:])
    assert health.command == "health" and health.log == args_of("daemon").log
    assert host_path("daemon", health.log) is None, "the log directory is a named volume, not a bind mount"


# ----------------------------------------------------------------------------- Dockerfile


def test_dockerfile_is_slim_python_311_and_runs_as_a_non_root_user():
    ins = dockerfile_instructions()
    assert all(arg.split()[0] == "python:3.11-slim" for w, arg in ins if w == "FROM")
    users = [arg for w, arg in final_stage() if w == "USER"]
    assert users and users[-1] not in ("root", "0") and not users[-1].startswith(("root:", "0:"))
    stage = [w for w, _ in final_stage()]
    assert stage.index("USER") < stage.index("CMD")


def test_dockerfile_healthcheck_and_cmd_are_valid_invocations():
    stage = dict(final_stage())
    options, _, cmd = stage["HEALTHCHECK"].partition("CMD ")
    assert "--start-period=" in options and "--interval=" in options
    health = parse(json.loads(cmd))
    assert health.command == "health" and health.log == args_of("daemon").log
    default = parse(json.loads(stage["CMD"]))
    assert default.command == "run" and default.log == health.log
    assert (default.autopilot, default.target) == (args_of("daemon").autopilot, args_of("daemon").target)
    # the image carries config/ at /config (compose mounts the same directory over it)
    assert any(arg.split() == ["config/", "/config/"] for w, arg in final_stage() if w == "COPY")
    if default.config is not None:
        load_config(ROOT / "config" / PurePosixPath(default.config).relative_to("/config"))
    # the log directory exists in the image and belongs to the runtime user
    assert any(health.log in arg and "install -d -o rmpf" in arg for w, arg in final_stage() if w == "RUN")


def test_dockerignore_sends_only_what_the_dockerfile_copies():
    rules = [x.strip() for x in (ROOT / ".dockerignore").read_text().splitlines() if x.strip() and not x.startswith("#")]
    assert rules[0] == "*"
    included = {r[1:].rstrip("/") for r in rules if r.startswith("!")}
    assert not included & {"tests", ".venv", ".git", "docs", "bench", "rmpf-logs", "rmpf-demo"}
    sources = []
    for word, arg in dockerfile_instructions():
        if word == "COPY" and not arg.startswith("--from"):
            sources += [s.rstrip("/") for s in arg.split()[:-1]]
    assert sources and set(sources) <= included
    assert all((ROOT / s).exists() for s in sources)


# ----------------------------------------------------------------------------- the stack, locally


def status(log_dir: Path) -> dict[str, Any]:
    try:
        return json.loads((log_dir / "status.json").read_text())
    except (OSError, ValueError):
        return {}


def start_order() -> list[str]:
    order: list[str] = []
    while len(order) < len(SERVICES):
        ready = [n for n in sorted(SERVICES) if n not in order and set(SERVICES[n].get("depends_on", [])) <= set(order)]
        assert ready, "depends_on has a cycle"
        order += ready
    return order


class Localizer:
    """Rewrites a service's argv for one host: service names and 0.0.0.0 -> 127.0.0.1, each
    compose port -> a free loopback port (TCP for tcp/ locators, UDP otherwise), container
    paths -> host paths (named volumes under ``volume_root``)."""

    HOSTS = sorted(SERVICES) + ["0.0.0.0"]
    ADDRESS = re.compile(r"(?<![A-Za-z0-9.\-])(?P<host>" + "|".join(map(re.escape, HOSTS)) + r"):(?P<port>\d+)")

    def __init__(self, volume_root: Path) -> None:
        self.volume_root = volume_root
        self.ports: dict[int, int] = {}

    def _address(self, arg: str) -> str:
        def sub(m: re.Match[str]) -> str:
            port = int(m.group("port"))
            if port not in self.ports:
                self.ports[port] = free_port(socket.SOCK_STREAM if "tcp/" in arg else socket.SOCK_DGRAM)
            return f"127.0.0.1:{self.ports[port]}"

        return self.ADDRESS.sub(sub, arg)

    def argv(self, name: str, argv: list[str]) -> list[str]:
        out = []
        for arg in argv:
            path = host_path(name, arg, self.volume_root) if arg.startswith("/") else None
            out.append(str(path) if path is not None else self._address(arg))
        return out


def test_the_stack_runs_as_local_processes_until_healthy_and_engaged(tmp_path):
    for volume in COMPOSE["volumes"]:
        (tmp_path / volume).mkdir()
    local = Localizer(tmp_path)
    log_dir = Path(local.argv("daemon", [args_of("daemon").log])[0])
    health_argv = local.argv("daemon", SERVICES["daemon"]["healthcheck"]["test"][1:])
    procs: dict[str, Proc] = {}
    try:
        # depends_on only orders the starts (service_started): nobody waits for READY, as in compose
        for name in start_order():
            argv = local.argv(name, command(name))
            procs[name] = Proc(["-m", MODULES[argv[0]], *argv[1:]])
        for name, proc in procs.items():
            assert proc.wait_line("READY", 20.0), (name, proc.err)
        assert wait_for(lambda: rmpf_link_main(health_argv[1:]) == 0, 20.0), status(log_dir)
        assert wait_for(lambda: status(log_dir).get("state") == "ENGAGED", 30.0), (status(log_dir), procs["daemon"].lines)
        assert rmpf_link_main(health_argv[1:]) == 0
    finally:
        codes = {name: procs[name].stop(signal.SIGTERM) for name in reversed(list(procs))}  # as `docker compose down`
    assert codes == {name: 0 for name in SERVICES}, {n: p.err[-5:] for n, p in procs.items()}
    assert rmpf_link_main(health_argv[1:]) == 1  # a stopped daemon is unhealthy
    summary = json.loads((log_dir / "summary.json").read_text())
    assert summary["setpoints_sent"] > 0 and summary["target_samples_accepted"] > 0
    for name in ("target", "vehicle"):
        truth = Path(local.argv(name, [args_of(name).truth])[0])
        assert truth.parent == log_dir and truth.stat().st_size > 0
