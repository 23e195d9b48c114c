"""Real OS processes over real Zenoh sessions on loopback: typed exchange, status, rejections."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time

import msgpack

from retrace import messages
from retrace.bus import keys
from retrace.bus.config import BusConfig
from retrace.bus.session import Bus
from retrace.cli import status as status_cli
from tests.conftest import ROOT, wait_for


def _pong_status(bus: Bus) -> messages.ProcessStatus | None:
    replies = bus.request(bus.keys.service_pattern("status", kind="pong"), messages.ProcessStatus, timeout_s=1.0)
    return replies[0] if replies else None


def _ping_until_answered(bus: Bus, n: int = 5, timeout_s: float = 10.0) -> list[messages.Pong]:
    got: list[messages.Pong] = []
    bus.subscribe(keys.PONG, messages.Pong, got.append)
    pub = bus.publisher(keys.PING, messages.Ping)
    assert pub.wait_matched(timeout_s), "no pong process matched"
    end = time.monotonic() + timeout_s
    while len(got) < n and time.monotonic() < end:
        pub.put(messages.Ping(pub.next_seq(), time.time_ns(), ""))
        time.sleep(0.05)
    return got


def test_two_processes_exchange_typed_messages(processes, bus_env) -> None:
    pong = processes.start("pong")
    ping = subprocess.run([sys.executable, "-m", "retrace", "ping", "-n", "50", "--interval", "0.005"],
                          env=processes.env, capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert ping.returncode == 0, ping.stdout + ping.stderr
    assert "50/50 pongs" in ping.stdout
    assert pong.poll() is None


def test_status_sees_process_appear_and_vanish_on_sigkill(processes, bus) -> None:
    proc = processes.start("pong", "--name", "victim")
    assert wait_for(lambda: any(r["name"] == "victim" for r in status_cli.collect(bus)), 15)
    row = next(r for r in status_cli.collect(bus) if r["name"] == "victim")
    assert row["pid"] == proc.pid and row["state"] == "serving"
    proc.send_signal(signal.SIGKILL)
    proc.wait(5)
    assert wait_for(lambda: not any(r["name"] == "victim" for r in status_cli.collect(bus)), 10)


def test_status_command_prints_table_and_json(processes) -> None:
    processes.start("pong", "--name", "tabled")
    def run(*extra: str) -> str:
        return subprocess.run([sys.executable, "-m", "retrace", "status", "--wait", "1.0", *extra],
                              env=processes.env, capture_output=True, text=True, timeout=60, cwd=ROOT).stdout
    assert wait_for(lambda: "tabled" in run(), 20)
    rows = json.loads(run("--json"))
    assert [r["name"] for r in rows if r["kind"] == "pong"] == ["tabled"]


def test_bad_payloads_are_counted_and_process_keeps_serving(processes, bus) -> None:
    processes.start("pong")
    assert len(_ping_until_answered(bus, 2)) >= 2
    before = _pong_status(bus)
    assert before is not None
    ping_key = bus.keys.data(keys.PING)
    good = msgpack.unpackb(messages.encode(messages.Ping(1, time.time_ns(), "")))
    malformed = b"\x93not msgpack at all\xc1"
    wrong_version = msgpack.packb({**good, "v": 99})
    nan_field = msgpack.packb({**good, "stamp_ns": float("nan")})
    wrong_type = messages.encode(messages.Pong(1, 1, "", 1, 1))
    for payload in (malformed, wrong_version, nan_field, wrong_type):
        bus.session.put(ping_key, payload)
    assert wait_for(lambda: (_pong_status(bus) or before).counters.get("rejected", 0)
                    >= before.counters.get("rejected", 0) + 4, 10)
    # still serving after the garbage
    assert len(_ping_until_answered(bus, 3)) >= 3


def test_rejections_are_logged_with_reason(processes, bus) -> None:
    proc = processes.start("pong")
    _ping_until_answered(bus, 1)
    bus.session.put(bus.keys.data(keys.PING), msgpack.packb({"type": "retrace.Ping", "v": 7}))
    assert wait_for(lambda: "schema version 7" in processes.log_of(proc), 10)


def test_echo_prints_decoded_messages(processes, bus) -> None:
    echo = subprocess.Popen([sys.executable, "-m", "retrace", "echo", "odom", "-n", "3", "--json",
                             "--timeout", "30"], env=processes.env, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        pub = bus.publisher(keys.ODOM, messages.WheelOdometry)
        assert pub.wait_matched(20)
        stop = threading.Event()

        def publish() -> None:
            while not stop.is_set():
                pub.put(messages.WheelOdometry(pub.next_seq(), time.time_ns(), "odom",
                                               1.5, 0, 0, 0, 0, 0, 0, 0, 0))
                time.sleep(0.02)

        threading.Thread(target=publish, daemon=True).start()
        out, _ = echo.communicate(timeout=30)
        stop.set()
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
    lines = [json.loads(line) for line in out.splitlines()]
    assert len(lines) == 3
    assert all(line["type"] == "retrace.WheelOdometry" and line["x_m"] == 1.5 for line in lines)
    assert lines[0]["key"].endswith("/odom")


def test_latest_subscription_keeps_only_newest(bus) -> None:
    other = Bus(bus.keys.robot)
    try:
        latest = bus.latest(keys.CAMERA_IMAGE, messages.Image)
        pub = other.publisher(keys.CAMERA_IMAGE, messages.Image)
        assert pub.wait_matched(10)
        for i in range(20):
            pub.put(messages.Image(i + 1, i, "cam", 2, 1, "mono8", bytes(2)))
        time.sleep(0.5)
        frame = latest.take(1.0)
        assert frame is not None and frame.seq == 20
        assert latest.take() is None
    finally:
        other.close()


def test_request_reply_with_selector_parameters(bus) -> None:
    key = bus.keys.singleton_service("echo", "params")

    def handler(params: dict[str, str], payload: bytes | None) -> messages.ServiceReply:
        return messages.ServiceReply(0, time.time_ns(), "", True, "seen", dict(params))

    bus.serve(key, handler)
    other = Bus(bus.keys.robot)
    try:
        assert wait_for(lambda: bool(other.request(key, messages.ServiceReply)), 10)
        replies = other.request(key, messages.ServiceReply, parameters={"name": "smc", "k1": "16.5"})
        assert [r.values for r in replies] == [{"name": "smc", "k1": "16.5"}]
    finally:
        other.close()


def _port_free(endpoint: str) -> bool:
    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    with socket.socket() as probe:
        try:
            probe.bind((host, int(port)))
        except OSError:
            return False
        return True


def test_a_tool_joins_the_rendezvous_but_never_holds_it(bus_env) -> None:
    """A tool that runs before a process (say `retrace status` while `retrace up` starts) must not
    take the host's rendezvous: the process takes it when it comes, and the tool finds it there."""
    rendezvous = bus_env["RETRACE_RENDEZVOUS"]
    tool = Bus(bus_env["RETRACE_ROBOT"], BusConfig(hold_rendezvous=False))
    process = None
    try:
        assert _port_free(rendezvous)
        process = Bus(bus_env["RETRACE_ROBOT"], BusConfig())
        assert not _port_free(rendezvous)
        key = process.keys.singleton_service("control", "select")
        process.serve(key, lambda params, payload: messages.ServiceReply(0, time.time_ns(), "", True, "here", {}))
        # the tool reconnects in the background; asking until answered covers that and the routing
        replies = tool.request(key, messages.ServiceReply, timeout_s=5.0, until_answered=True)
        assert [r.message for r in replies] == ["here"]
    finally:
        tool.close()
        if process is not None:
            process.close()
