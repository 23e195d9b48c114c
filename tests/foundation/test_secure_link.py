"""A secured robot–laptop link: TLS + user/password between two launchers; a peer without the
credentials neither joins nor reaches a robot process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from retrace import messages
from retrace.bus import keys
from retrace.bus.config import BusConfig
from retrace.bus.session import Bus
from retrace.cli import status as status_cli
from retrace.launch.security import make_secure_link
from tests.conftest import ROOT, free_port, stop_processes, wait_for

LAUNCH = """
robot = "{robot}"

[hosts.robot]
zenoh_config = "{robot_cfg}"

[hosts.laptop]
zenoh_config = "{laptop_cfg}"

[[process]]
name = "robot-pong"
host = "robot"
command = "pong"

[[process]]
name = "laptop-pong"
host = "laptop"
command = "pong"
"""


def _pong_received(bus: Bus, name: str) -> int | None:
    for s in bus.request(bus.keys.service_pattern("status", kind="pong", name=name), messages.ProcessStatus):
        return s.counters.get("received", 0)
    return None


def test_secured_split(tmp_path: Path, bus_env, monkeypatch) -> None:
    port = free_port()
    link = make_secure_link(tmp_path / "certs", "127.0.0.1", port, days=2, listen_address="127.0.0.1")
    assert oct(link.users_file.stat().st_mode & 0o777) == "0o600"
    launch = tmp_path / "secure.toml"
    robot = bus_env["RETRACE_ROBOT"]
    launch.write_text(LAUNCH.format(robot=robot, robot_cfg=link.robot_config, laptop_cfg=link.laptop_config))
    env = {**os.environ, **bus_env, "RETRACE_RENDEZVOUS": "off"}
    ups = [subprocess.Popen([sys.executable, "-m", "retrace", "up", str(launch), "--host", host],
                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
           for host in ("robot", "laptop")]
    monkeypatch.setenv("RETRACE_RENDEZVOUS", "off")
    wrong_password = tmp_path / "wrong.json5"
    wrong_password.write_text(json.dumps({
        "mode": "peer", "connect": {"endpoints": [f"tls/127.0.0.1:{port}"]},
        "transport": {"link": {"tls": {"root_ca_certificate": str(link.ca_certificate)}},
                      "auth": {"usrpwd": {"user": "laptop", "password": "guessed"}}}}))
    insider = Bus(robot, BusConfig(config_file=str(link.laptop_config)))
    rogue = Bus(robot, BusConfig(connect=(f"tls/127.0.0.1:{port}",)))
    plain = Bus(robot, BusConfig(connect=(f"tcp/127.0.0.1:{port}",)))
    guesser = Bus(robot, BusConfig(config_file=str(wrong_password)))
    try:
        # the credentialed side sees both hosts' processes across the TLS link
        assert wait_for(lambda: {r["name"] for r in status_cli.collect(insider)} >=
                        {"robot", "laptop", "robot-pong", "laptop-pong"}, 30)
        # peers without credentials see nothing and their messages reach no one
        time.sleep(1.0)
        for outsider in (rogue, plain, guesser):
            assert outsider.alive(f"{outsider.keys.prefix}/@live/**") == []
        before = _pong_received(insider, "robot-pong")
        assert before is not None
        for outsider in (rogue, plain, guesser):
            pub = outsider.publisher(keys.PING, messages.Ping, command=True)
            for _ in range(20):
                pub.put(messages.Ping(pub.next_seq(), time.time_ns(), ""))
                time.sleep(0.01)
        time.sleep(0.5)
        assert _pong_received(insider, "robot-pong") == before
        # while the insider's pings do arrive
        pub = insider.publisher(keys.PING, messages.Ping, command=True)
        assert pub.wait_matched(10)  # a put before the route exists is lost (docs/zenoh-mcap.md pitfall 14)

        def ping_arrives() -> bool:
            pub.put(messages.Ping(pub.next_seq(), time.time_ns(), ""))
            return (_pong_received(insider, "robot-pong") or 0) >= before + 5

        assert wait_for(ping_arrives, 15, interval_s=0.1)
    finally:
        for b in (insider, rogue, plain, guesser):
            b.close()
        stop_processes(ups)
