"""`retrace up` refuses to listen beyond loopback when nobody has to log in (anyone on the network
could publish cmd_vel), unless told --insecure; and `retrace secure init` never overwrites
credentials, and never replaces a CA."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from retrace.bus.config import BusConfig, build_zenoh_config
from retrace.cli import secure as secure_cli
from retrace.launch.security import CA_FILES, LEAF_FILES, exposure, is_loopback
from tests.conftest import ROOT, free_port, wait_for


@pytest.mark.parametrize(("endpoint", "loopback"), [
    ("tcp/127.0.0.1:7447", True), ("tcp/127.0.0.2:7447", True), ("tls/[::1]:7447", True),
    ("tcp/localhost:7447", True), ("unixsock-stream//tmp/z.sock", True),
    ("tcp/0.0.0.0:7447", False), ("tcp/[::]:7447", False), ("tcp/192.168.131.1:7447#iface=eth0", False),
    ("udp/10.0.0.2:7447", False), ("tcp/robot.local:7447", False),
])
def test_loopback_endpoints(endpoint: str, loopback: bool) -> None:
    assert is_loopback(endpoint) is loopback


def _config(tmp_path: Path, body: dict) -> str:
    path = tmp_path / "zenoh.json5"
    path.write_text(json.dumps(body))
    return str(path)


def test_exposure_needs_a_login_or_client_certificates(tmp_path: Path) -> None:
    assert exposure(build_zenoh_config(BusConfig(listen=("tcp/127.0.0.1:7447",)))) is None
    assert exposure(build_zenoh_config(BusConfig())) is None  # the default: a random loopback port
    plain = exposure(build_zenoh_config(BusConfig(mode="router", listen=("tcp/0.0.0.0:7447",))))
    assert plain and "tcp/0.0.0.0:7447" in plain and "no TLS and no authentication" in plain
    tls_only = _config(tmp_path, {"listen": {"endpoints": ["tls/0.0.0.0:7447"]}})
    assert "TLS without client authentication" in exposure(build_zenoh_config(BusConfig(config_file=tls_only)))
    users = tmp_path / "users.txt"
    users.write_text("robot:pw\n")
    login = _config(tmp_path, {"listen": {"endpoints": ["tcp/0.0.0.0:7447"]},
                               "transport": {"auth": {"usrpwd": {"dictionary_file": str(users)}}}})
    assert exposure(build_zenoh_config(BusConfig(config_file=login))) is None
    mtls = _config(tmp_path, {"listen": {"endpoints": ["tls/0.0.0.0:7447"]},
                              "transport": {"link": {"tls": {"enable_mtls": True}}}})
    assert exposure(build_zenoh_config(BusConfig(config_file=mtls))) is None


LAUNCH = """
robot = "{robot}"

[hosts.robot]
listen = ["tcp/0.0.0.0:{port}"]

[[process]]
name = "pong"
host = "robot"
command = "pong"
"""


@pytest.mark.slow
def test_up_refuses_an_open_listener_unless_insecure(tmp_path: Path, bus_env) -> None:
    launch = tmp_path / "open.toml"
    launch.write_text(LAUNCH.format(robot=bus_env["RETRACE_ROBOT"], port=free_port()))
    env = {**os.environ, **bus_env}
    refused = subprocess.run([sys.executable, "-m", "retrace", "up", str(launch)], env=env, cwd=ROOT,
                             capture_output=True, text=True, timeout=60)
    assert refused.returncode == 1 and refused.stdout == ""
    assert refused.stderr.count("\n") == 1 and "refusing to start" in refused.stderr
    assert "--insecure" in refused.stderr and "Traceback" not in refused.stderr
    log = tmp_path / "up.log"
    with log.open("wb") as out:
        up = subprocess.Popen([sys.executable, "-m", "retrace", "up", str(launch), "--insecure"], env=env,
                              cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
    try:
        assert wait_for(lambda: b"started pong" in log.read_bytes(), 30), log.read_text()
        assert b"--insecure: listening on tcp/0.0.0.0" in log.read_bytes()
        up.send_signal(signal.SIGTERM)
        assert up.wait(20) == 0
    finally:
        if up.poll() is None:
            up.kill()
            up.wait()


def _files(folder: Path) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in (*CA_FILES, *LEAF_FILES) if (folder / name).exists()}


def _init(folder: Path, *extra: str) -> int:
    return secure_cli.main(["init", str(folder), "--robot-address", "192.168.131.1", "--days", "2", *extra])


def test_secure_init_never_overwrites_and_keeps_the_ca(tmp_path: Path, capsys) -> None:
    folder = tmp_path / "certs"
    assert _init(folder) == 0
    first = _files(folder)
    assert set(first) == {*CA_FILES, *LEAF_FILES}  # all 8
    capsys.readouterr()
    time.sleep(0.01)
    assert _init(folder) == 1  # an existing folder of credentials: refused, nothing touched
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--force" in err and "already holds credentials" in err
    assert _files(folder) == first
    assert _init(folder, "--force") == 0  # new robot certificate, passwords, configs; the same CA
    second = _files(folder)
    assert second["ca.key"] == first["ca.key"] and second["ca.pem"] == first["ca.pem"]
    assert second["robot.pem"] != first["robot.pem"] and second["users.txt"] != first["users.txt"]
    verify = subprocess.run(["openssl", "verify", "-CAfile", str(folder / "ca.pem"), str(folder / "robot.pem")],
                            capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr  # the laptop's old copy of ca.pem still trusts the robot
    assert [p.name for p in folder.iterdir() if p.name.startswith(".")] == []  # no scratch left
    (folder / "ca.key").unlink()  # half a CA: nothing can be issued from it, and it is not replaced
    assert _init(folder, "--force") == 1
    assert "never replaced" in capsys.readouterr().err
    assert _files(folder) == {k: v for k, v in second.items() if k != "ca.key"}
