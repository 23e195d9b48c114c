"""`retrace topic hz` / `topic list` and the rate window behind them: rates judged by message
stamps (exact whatever the scheduler does) and by arrival; publishers from status replies."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time

import pytest

from retrace import messages
from retrace.bus.traffic import TrafficWindow, rate_of
from retrace.cli.status import add_rates, format_table
from retrace.cli.topic import rate_line
from tests.conftest import ROOT


def test_rates_by_stamp_and_by_arrival_are_told_apart():
    window = TrafficWindow(size=50)
    for i in range(200):  # 10 Hz of stamps arriving at 20 Hz: sim time runs twice as fast as the wall clock
        window.add(arrival_s=0.05 * i, stamp_ns=i * 100_000_000, size_bytes=100 + i % 2, type_name="retrace.Image")
    s = window.summary()
    assert s.messages == 200 and s.type_name == "retrace.Image"
    assert s.by_stamp.hz == pytest.approx(10.0) and s.by_arrival.hz == pytest.approx(20.0)
    assert s.by_stamp.min_period_s == pytest.approx(0.1) and s.by_stamp.std_period_s == pytest.approx(0.0, abs=1e-9)
    line = rate_line(s)
    assert "10.00 Hz by stamp" in line and "20.00 Hz by arrival" in line and "2.00× the wall clock" in line


def test_out_of_order_stamps_are_counted_and_rated_in_stamp_order():
    window = TrafficWindow()
    for i, stamp in enumerate((0, 200, 100, 300, 400)):
        window.add(i * 0.1, stamp * 1_000_000, 10)
    s = window.summary()
    assert s.stamps_out_of_order == 1
    assert s.by_stamp.hz == pytest.approx(10.0) and s.by_stamp.max_period_s == pytest.approx(0.1)
    assert rate_of([1.0]) is None and rate_of([1.0, 1.0]) is None


def test_status_watch_shows_rates_between_refreshes():
    previous: dict = {}
    rows = [{"kind": "camera", "name": "camera", "instance": "ab", "pid": 1, "state": "running", "uptime_s": 1.0,
             "counters": {"frames": 10, "published": 10}}]
    add_rates(rows, previous, 100.0)
    assert "rates_per_s" not in rows[0]
    rows = [{**rows[0], "counters": {"frames": 30, "published": 30}}]
    add_rates(rows, previous, 102.0)
    assert rows[0]["rates_per_s"] == {"frames": 10.0, "published": 10.0}
    assert "frames=30 (10.0/s)" in format_table(rows)


def _publish_odometry(bus, stop: threading.Event) -> None:
    pub = bus.publisher("odom", messages.WheelOdometry)
    i = 0
    while not stop.is_set():
        i += 1
        pub.put(messages.WheelOdometry(i, i * 20_000_000, "odom", 0, 0, 0, 0, 0, 0, 0, 0, 0))  # 50 Hz of stamps
        time.sleep(0.01)  # sent about twice as fast as its stamps advance


@pytest.mark.slow
def test_topic_hz_and_list_report_rates_types_and_publishers(processes, bus):
    processes.start("pong")  # a real process: its declared keys and its log lines
    stop = threading.Event()
    sender = threading.Thread(target=_publish_odometry, args=(bus, stop), daemon=True)
    sender.start()
    try:
        hz = subprocess.run([sys.executable, "-m", "retrace", "topic", "hz", "odom", "--duration", "3",
                             "--interval", "1", "--json"], env={**os.environ}, cwd=ROOT, capture_output=True,
                            text=True, timeout=60)
        deadline = time.monotonic() + 40
        rows: dict = {}
        while time.monotonic() < deadline and not rows.get("@log/pong/pong", {}).get("publishers"):
            listing = subprocess.run([sys.executable, "-m", "retrace", "topic", "list", "--json", "--duration", "1"],
                                     env={**os.environ}, cwd=ROOT, capture_output=True, text=True, timeout=60)
            assert listing.returncode == 0, listing.stderr
            rows = {r["key"].split("/", 2)[2]: r for r in json.loads(listing.stdout)}
    finally:
        stop.set()
        sender.join(5)
    assert hz.returncode == 0, hz.stderr
    last = json.loads(hz.stdout.splitlines()[-1])
    assert last["key"].endswith("/odom") and last["type"] == "retrace.WheelOdometry"
    assert last["by_stamp"]["hz"] == pytest.approx(50.0, abs=1e-6)  # stamps: exact, whatever the scheduler
    assert 40.0 < last["by_arrival"]["hz"] < 110.0  # arrival: about 100 Hz (sleep granularity, load)
    assert rows["odom"]["type"] == "retrace.WheelOdometry" and rows["odom"]["by_stamp"]["hz"] == pytest.approx(50.0)
    assert rows["@log/pong/pong"]["publishers"] == ["pong/pong"]  # process log lines, by their process
    assert rows["diagnostics/pong"]["publishers"] == ["pong/pong"] and rows["diagnostics/pong"]["messages"] == 0
