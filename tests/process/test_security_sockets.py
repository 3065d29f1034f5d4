"""Signing and HMAC over real sockets: the daemon and the SITL as processes, Zenoh TLS/mTLS (split from lockstep/test_security)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import stat
import subprocess
import threading
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from rmpf_link.codec.keys import key_from_passphrase, write_key_file
from rmpf_link.codec.wire import TargetSample, encode_sample
from rmpf_link.mavlink.signing import signing_timestamp
from tests.helpers.procs import Proc, free_port, wait_for
from tests.lockstep.test_faults_target import BOAT
from tests.lockstep.test_security import ARM, HOLD, WRONG, codec, is_signed


def tlog_frames(path: Path) -> list[bytes]:
    """The raw packets of a telemetry.tlog (8-byte big-endian microseconds, then the packet)."""
    data, out, i = path.read_bytes(), [], 0
    while i + 8 < len(data):
        i += 8
        magic, n = data[i], data[i + 1]
        size = n + 12 + (13 if data[i + 2] & 1 else 0) if magic == 0xFD else n + 8
        out.append(data[i : i + size])
        i += size
    return out


def test_signed_daemon_and_sitl_over_sockets_reject_forged_commands_and_samples(tmp_path):
    mav_key_file, target_key_file = tmp_path / "mavlink.key", tmp_path / "target.key"
    write_key_file(mav_key_file, "mavlink passphrase for the test")
    target_key = write_key_file(target_key_file, "target passphrase for the test")
    assert stat.S_IMODE(os.stat(mav_key_file).st_mode) == 0o600
    data = {k: dict(v) for k, v in BOAT.items()}
    data["vehicle_sim"].update(nav_ready_s=0.5, signing_key_file=str(mav_key_file))
    data["autopilot_link"] = {"signing_key_file": str(mav_key_file)}
    data["target_link"] = {"hmac_key_file": str(target_key_file)}
    cfg = tmp_path / "signed.yaml"
    cfg.write_text(json.dumps(data))
    v_port, t_port = free_port(), free_port()
    target_uri, log = f"udp://127.0.0.1:{t_port}", tmp_path / "log"
    # the vehicle listens, so a third party can reach it (udpin also sends it everything the vehicle sends)
    veh = Proc(["-m", "sim.cli", "vehicle", "--config", str(cfg), "--mavlink", f"udpin:127.0.0.1:{v_port}"])
    procs = [veh]
    try:
        assert veh.wait_line("READY", 30.0), veh.err
        daemon = Proc(["-m", "rmpf_link.cli", "run", "--config", str(cfg), "--mavlink", f"udpout:127.0.0.1:{v_port}",
                       "--target", target_uri, "--log", str(log), "--auto-engage"])
        procs.append(daemon)
        assert daemon.wait_line("READY", 30.0), daemon.err
        tgt = Proc(["-m", "sim.cli", "target", "--config", str(cfg), "--target", target_uri])
        procs.append(tgt)
        assert tgt.wait_line("READY", 30.0), tgt.err

        def st() -> dict:
            try:
                return json.loads((log / "status.json").read_text())
            except (OSError, ValueError):
                return {}

        assert wait_for(lambda: st().get("state") == "ENGAGED", 40.0), (st(), daemon.lines, daemon.err)
        assert wait_for(lambda: (st().get("mpf_error_m") or 99.0) < 5.0, 30.0), st()

        # ---- MAVLink attacks on the vehicle's port
        now_ts = signing_timestamp(time.time())
        hold = mav.MAVLink_command_long_message(1, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, HOLD, 0, 0, 0, 0, 0)
        disarm = mav.MAVLink_command_long_message(1, 1, ARM, 0, 0, 21196, 0, 0, 0, 0, 0)
        frames = [m.pack(codec(255, 190)) for m in (hold, disarm)] * 2
        frames += [m.pack(codec(255, 190, WRONG, now_ts + i)) for i, m in enumerate((hold, disarm, hold, disarm))]
        captured = [f for f in tlog_frames(log / "telemetry.tlog") if f[0] == 0xFD and f[5:7] == b"\x01\xbf"
                    and int.from_bytes(f[7:10], "little") in (mav.MAVLINK_MSG_ID_COMMAND_LONG, 84)]
        assert len(captured) > 10 and all(is_signed(f) for f in captured)
        replayed = captured[:4] + captured[-4:]  # the daemon's own signed commands and setpoints, again
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
            for f in frames + replayed:
                attacker.sendto(f, ("127.0.0.1", v_port))

            # ---- a flood of forged target samples at the daemon's target port, ~1 kHz for 6 s
            sent = 0
            done = threading.Event()
            states, errors = [], []
            t_end = time.monotonic() + 6.0
            seq = 10**6
            while time.monotonic() < t_end:
                s = TargetSample(seq, time.time(), "ned", (0.0, 40.0, 0.0), 0.0, None, None, 1)
                batch = [encode_sample(s), encode_sample(s, WRONG)]
                b = bytearray(batch[1])
                b[20] ^= 1  # and a tampered copy of a tagged one
                batch.append(bytes(b))
                for _ in range(17):
                    for x in batch:
                        attacker.sendto(x, ("127.0.0.1", t_port))
                        sent += 1
                seq += 1
                cur = st()
                states.append(cur.get("state"))
                errors.append(cur.get("mpf_error_m") or 0.0)
                done.wait(0.05)
        # the vehicle followed the genuine target all along, commanded by the daemon alone
        assert set(states) == {"ENGAGED"}, states
        assert max(errors) < 6.0, errors
        assert wait_for(lambda: st().get("target_samples_rejected", 0) >= 0.5 * sent, 10.0), (st(), sent)
    finally:
        rc = procs[1].stop(signal.SIGTERM) if len(procs) > 1 else None
        for p in procs[2:] + procs[:1]:
            p.stop(signal.SIGINT)
    assert rc == 0, daemon.err
    summary = json.loads((log / "summary.json").read_text())
    rej = summary["target_rejections"]
    assert rej["bad_tag"] >= 0.95 * sent, (rej, summary["target_link"], sent)  # fused on arrival: no queue to drop from
    assert summary["target_samples_accepted"] > 10 and set(k for k, n in rej.items() if n) <= {"bad_tag", "stale"}
    assert summary["autopilot"]["frames_rejected_signature"] == 0  # nothing forged reached the daemon's port
    assert wait_for(lambda: any("counters " in x for x in veh.err), 5.0), veh.err
    counters = json.loads(next(x for x in veh.err if "counters " in x).split("counters ", 1)[1])
    print(f"sockets: {sent} forged samples sent, rejections {rej}, link {summary['target_link']}, "
          f"accepted {summary['target_samples_accepted']}; vehicle {counters}; max error seen {max(errors):.2f} m")
    assert counters["rejected_unsigned"] >= 4 and counters["rejected_bad_signature"] >= 4 + len(replayed), counters
    # key handling: no key or passphrase in any log, status, summary or output
    secrets = [b"mavlink passphrase for the test", b"target passphrase for the test",
               key_from_passphrase("mavlink passphrase for the test"), target_key]
    secrets += [k.hex().encode() for k in secrets[2:]]
    outputs = "\n".join(sum((p.lines + p.err for p in procs), [])).encode()
    for blob in [outputs] + [f.read_bytes() for f in log.iterdir()]:
        assert not any(s in blob for s in secrets)


# ============================================================================= Zenoh TLS / access control


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    """A test CA, a server certificate (localhost, 127.0.0.1), a client one, and a rogue CA's client."""
    assert shutil.which("openssl"), "the openssl CLI (Debian's openssl package) makes the test certificates"
    d = tmp_path_factory.mktemp("pki")

    def sh(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=d, check=True, capture_output=True, timeout=30)

    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    (d / "server.cnf").write_text("basicConstraints=CA:FALSE\nsubjectAltName=DNS:localhost,IP:127.0.0.1\n"
                                  "keyUsage=digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\n")
    (d / "client.cnf").write_text("basicConstraints=CA:FALSE\nkeyUsage=digitalSignature\nextendedKeyUsage=clientAuth\n")
    for ca in ("ca", "rogue_ca"):
        sh("req", "-x509", *ec, "-keyout", f"{ca}_key.pem", "-out", f"{ca}.pem", "-days", "2", "-subj", f"/CN={ca}")
    for name, ca, cn, ext in (("server", "ca", "rmpf-target", "server.cnf"), ("client", "ca", "rmpf-daemon", "client.cnf"),
                              ("rogue", "rogue_ca", "rmpf-daemon", "client.cnf")):
        sh("req", *ec, "-keyout", f"{name}_key.pem", "-out", f"{name}.csr", "-subj", f"/CN={cn}")
        sh("x509", "-req", "-in", f"{name}.csr", "-CA", f"{ca}.pem", "-CAkey", f"{ca}_key.pem", "-CAcreateserial",
           "-out", f"{name}.pem", "-days", "2", "-extfile", ext)
    return d


def zenoh_exchange(pub_uri: str, sub_uri: str, wait_s: float) -> int:
    """Publish through rmpf_link's target publisher until rmpf_link's subscriber gets a sample (or
    ``wait_s`` passes); the number of samples received."""
    from rmpf_link.links.base import DatumQueue
    from rmpf_link.links.factory import open_publisher, open_subscriber

    pub = open_publisher(pub_uri)
    q = DatumQueue(maxlen=100)
    sub = open_subscriber(sub_uri, q)
    got = threading.Event()
    try:
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and not q.put_count:
            pub.publish(b"sample")
            got.wait(0.05)
        return q.put_count
    finally:
        sub.close()
        pub.close()


def tls_locator(pki: Path, port: int, **cfg: str) -> str:
    return f"zenoh://tls/localhost:{port}#" + ";".join(f"{k}={v}" for k, v in cfg.items())


def test_zenoh_tls_target_link_through_the_uri(pki):
    """TLS needs no code: Zenoh reads the certificate files from the locator's #config part."""
    listen = {"listen_private_key_file": pki / "server_key.pem", "listen_certificate_file": pki / "server.pem"}
    port = free_port(socket.SOCK_STREAM)
    trust = tls_locator(pki, port, root_ca_certificate_file=pki / "ca.pem")
    assert zenoh_exchange(tls_locator(pki, port, **listen), trust, 10.0)
    port = free_port(socket.SOCK_STREAM)  # a daemon that trusts another CA: no session, nothing delivered
    other = tls_locator(pki, port, root_ca_certificate_file=pki / "rogue_ca.pem")
    assert not zenoh_exchange(tls_locator(pki, port, **listen), other, 2.0)
    port = free_port(socket.SOCK_STREAM)  # plain TCP to the TLS listener
    assert not zenoh_exchange(tls_locator(pki, port, **listen), f"zenoh://tcp/127.0.0.1:{port}", 2.0)


def test_zenoh_mutual_tls_admits_only_certified_peers(pki):
    listen = {"listen_private_key_file": pki / "server_key.pem", "listen_certificate_file": pki / "server.pem",
              "root_ca_certificate_file": pki / "ca.pem", "enable_mtls": "true"}
    client = {"root_ca_certificate_file": pki / "ca.pem", "enable_mtls": "true"}
    for name, delivered in (("client", True), ("rogue", False)):
        port = free_port(socket.SOCK_STREAM)
        connect = tls_locator(pki, port, **client, connect_private_key_file=pki / f"{name}_key.pem",
                              connect_certificate_file=pki / f"{name}.pem")
        assert bool(zenoh_exchange(tls_locator(pki, port, **listen), connect, 10.0 if delivered else 2.0)) == delivered


@pytest.mark.parametrize("allowed_cn, delivered", [("rmpf-target", True), ("someone-else", False)])
def test_zenoh_access_control_by_certificate_name(pki, tmp_path, allowed_cn, delivered):
    """Zenoh access_control through the daemon's own target link, from ``target_link.zenoh_config_file``:
    ingress puts on the key expression only from a certificate's common name (mutual TLS)."""
    import yaml

    from rmpf_link.config import TargetLinkConfig
    from rmpf_link.daemon.clock import SystemClock
    from rmpf_link.links import zenoh_config as zc
    from rmpf_link.links.base import DatumQueue
    from rmpf_link.links.factory import open_target_source

    port = free_port(socket.SOCK_STREAM)
    listen = (f"tls/localhost:{port}#listen_private_key_file={pki / 'server_key.pem'};"
              f"listen_certificate_file={pki / 'server.pem'};root_ca_certificate_file={pki / 'ca.pem'};enable_mtls=true")
    connect = (f"tls/localhost:{port}#root_ca_certificate_file={pki / 'ca.pem'};enable_mtls=true;"
               f"connect_private_key_file={pki / 'client_key.pem'};connect_certificate_file={pki / 'client.pem'}")
    acl = tmp_path / "zenoh-acl.yaml"
    acl.write_text(yaml.safe_dump({"access_control": {
        "enabled": True,
        "default_permission": "deny",
        "rules": [{"id": "target-pose", "messages": ["put", "declare_subscriber"], "flows": ["ingress", "egress"],
                   "permission": "allow", "key_exprs": ["rmpf/target/pose"]}],
        "subjects": [{"id": "target", "cert_common_names": [allowed_cn]}],
        "policies": [{"rules": ["target-pose"], "subjects": ["target"]}],
    }}))
    source = zc.open_session(zc.peer_listen(listen))
    queue = DatumQueue(maxlen=64)
    daemon_link = open_target_source(TargetLinkConfig(uri=f"zenoh://{connect}", zenoh_config_file=str(acl)), SystemClock(), queue)
    try:
        pub = source.declare_publisher("rmpf/target/pose")
        deadline = time.monotonic() + (10.0 if delivered else 2.0)
        got: list = []
        wake = threading.Event()
        while time.monotonic() < deadline and not got:
            pub.put(b"sample")
            wake.wait(0.05)
            got = queue.drain()
        assert bool(got) == delivered
    finally:
        daemon_link.close()
        source.close()
