"""`retrace teach` and `retrace repeat` as real processes, fed real corridor JPEGs over Zenoh."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from retrace import messages
from retrace.bus import keys
from retrace.camera.frames import image_message
from retrace.route import load_route
from tests.conftest import wait_for
from tests.planner.corridor import DATA

SPACING_M = 0.12  # above τ_s = 0.1 m: every taught frame becomes a keyframe


def jpeg_frames(kind: str, count: int) -> list[np.ndarray]:
    return [cv2.imread(str(p), cv2.IMREAD_COLOR) for p in sorted((DATA / kind).glob("*.jpg"))[:count]]


class Feeder:
    """Publishes odometry and camera frames as the robot's drivers would."""

    def __init__(self, bus) -> None:
        self.odom = bus.publisher(keys.ODOM, messages.WheelOdometry)
        self.camera = bus.publisher(keys.CAMERA_IMAGE, messages.Image)

    def wait_planner(self) -> None:
        assert self.odom.wait_matched(30) and self.camera.wait_matched(30), "planner did not subscribe"

    def odometry(self, stamp_ns: int, x_m: float, yaw_rad: float = 0.0) -> None:
        self.odom.put(messages.WheelOdometry(self.odom.next_seq(), stamp_ns, "odom", x_m, 0.0, yaw_rad,
                                             0.3, 0.0, x_m, x_m, 0.3, 0.3))

    def image(self, stamp_ns: int, frame: np.ndarray, encoding: str = "jpeg") -> None:
        self.camera.put(image_message(frame, self.camera.next_seq(), stamp_ns, encoding))


class Collector:
    """Collects what the planner publishes."""

    def __init__(self, bus) -> None:
        self.lock = threading.Lock()
        self.references: list[messages.Reference] = []
        self.corrections: list[messages.Correction] = []
        self.states: list[messages.PlannerState] = []
        bus.subscribe(keys.PLANNER_REFERENCE, messages.Reference, self._add(self.references))
        bus.subscribe(keys.PLANNER_CORRECTION, messages.Correction, self._add(self.corrections))
        bus.subscribe(keys.PLANNER_STATE, messages.PlannerState, self._add(self.states))

    def _add(self, items: list):
        def add(message) -> None:
            with self.lock:
                items.append(message)
        return add

    def state_names(self) -> list[str]:
        with self.lock:
            return [s.state for s in self.states]


def teach_route(processes, bus, route: Path, frames: int, kill: bool = False):
    collector = Collector(bus)
    proc = processes.start("teach", str(route))
    feeder = Feeder(bus)
    feeder.wait_planner()
    assert wait_for(lambda: "teaching" in collector.state_names(), 30)
    stamp = 0
    for i, frame in enumerate(jpeg_frames("ref", frames)):
        counted = lambda i=i: any(s.keyframe_count >= i + 1 for s in list(collector.states))  # noqa: E731
        for _attempt in range(50):  # the first messages after matching may still be in flight
            stamp += 100_000_000
            feeder.odometry(stamp, SPACING_M * i)
            time.sleep(0.01)
            feeder.image(stamp + 1, frame)
            if wait_for(counted, 0.5):
                break
        assert counted(), processes.log_of(proc)
    if kill:
        proc.send_signal(signal.SIGKILL)
    else:
        proc.send_signal(signal.SIGTERM)
    proc.wait(20)
    return proc, collector


def test_teach_saves_keyframes_and_survives_sigkill(processes, bus, tmp_path: Path) -> None:
    route = tmp_path / "corridor-route"
    _proc, collector = teach_route(processes, bus, route, frames=12, kill=True)
    loaded = load_route(route)
    assert len(loaded.keyframes) == 12
    assert np.allclose(loaded.poses[:, 0], SPACING_M * np.arange(12))
    assert loaded.camera_size == (160, 120) and loaded.config.teach.keyframe_distance_m == 0.1
    assert len(loaded.images()) == 12
    assert max(s.keyframe_count for s in collector.states) == 12


def test_repeat_publishes_references_corrections_and_goes_lost_on_garbage(processes, bus, tmp_path) -> None:
    route = tmp_path / "r"
    teach_route(processes, bus, route, frames=20)
    collector = Collector(bus)
    proc = processes.start("repeat", str(route), "--set", "lost_after_s=1.0", "--speed", "0.3")
    feeder = Feeder(bus)
    feeder.wait_planner()
    queries = jpeg_frames("query", 20)
    sent: list[int] = []
    stamp = 1_000_000_000
    for k in range(250):  # 50 Hz odometry, camera every 5th step, 0.3 m/s
        stamp += 20_000_000
        feeder.odometry(stamp, 0.006 * k)
        sent.append(stamp)
        if k % 5 == 0:
            feeder.image(stamp + 1, queries[min(19, int(0.006 * k / SPACING_M))],
                         "bgr8" if k % 2 else "jpeg")
        time.sleep(0.004)
    assert wait_for(lambda: len(collector.references) >= 0.9 * len(sent), 20), processes.log_of(proc)
    feeder.odometry(sent[-1], 0.0)  # a duplicate stamp: no reference for it
    assert "repeating" in collector.state_names()
    with collector.lock:
        refs = list(collector.references)
        corrections = list(collector.corrections)
    assert {r.stamp_ns for r in refs} <= set(sent)
    moving = [r for r in refs if not r.stop]
    assert len(moving) > 100 and max(r.vx_mps for r in moving) > 0.25
    steps = np.hypot(np.diff([r.x_m for r in moving]), np.diff([r.y_m for r in moving]))
    assert steps.max() < 0.05  # no jumps
    assert corrections and len(corrections[-1].keyframe_indices) == 9
    # The camera now shows noise (and a frame of the wrong size): the planner must stop.
    rng = np.random.default_rng(0)
    feeder.image(stamp + 2, np.zeros((50, 50, 3), np.uint8))
    for _ in range(8):  # the frame is taken once odometry its reorder window (0.1 s) later has come
        stamp += 20_000_000
        feeder.odometry(stamp, 1.5)
    assert wait_for(lambda: "differs from the route's" in processes.log_of(proc), 10)
    assert "50x50 differs from the route's 160x120: rejected" in processes.log_of(proc)
    for k in range(250, 500):
        stamp += 20_000_000
        feeder.odometry(stamp, 1.5 + 0.006 * (k - 250) * 0.1)
        if k % 5 == 0:
            feeder.image(stamp + 1, rng.integers(0, 256, (120, 160, 3)).astype(np.uint8), "bgr8")
        if "lost" in collector.state_names():
            break
        time.sleep(0.004)
    assert wait_for(lambda: "lost" in collector.state_names(), 10), processes.log_of(proc)
    lost = next(s for s in collector.states if s.state == "lost")
    assert "do not match" in lost.reason
    stamp += 20_000_000
    feeder.odometry(stamp, 1.6)
    assert wait_for(lambda: collector.references[-1].stamp_ns == stamp, 10)
    assert collector.references[-1].stop and collector.references[-1].vx_mps == 0.0
    assert proc.poll() is None  # still running, still safe


def test_repeat_refuses_a_foreign_route(processes, tmp_path: Path) -> None:
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "params.txt").write_text('{"resize": [44, 115], "patch_size": [9, 9]}')
    proc = processes.start("repeat", str(tmp_path / "foreign"))
    assert proc.wait(60) == 1
    log = processes.log_of(proc)
    assert "not a retrace route" in log and "Traceback" not in log


@pytest.fixture(autouse=True)
def _short_timeout():
    yield
