"""Crop and field of view are camera settings: `retrace camera` sends them with each frame,
teach stores them in the route, and repeat compares frames as the route says."""

from __future__ import annotations

import threading
import time

import pytest

from retrace import messages
from retrace.core.planner_config import CameraSettings, ConfigError, PlannerConfig
from retrace.route.format import load_route
from tests.conftest import ROOT, wait_for
from tests.planner.corridor import CORRIDOR_CAMERA, CORRIDOR_CONFIG


def test_settings_apply_to_the_planner_config():
    config = CameraSettings(fov_deg=90.0, crop_top=0.4).applied_to(PlannerConfig())
    assert (config.image.fov_deg, config.image.crop_top, config.image.crop_bottom) == (90.0, 0.4, 0.0)
    assert CameraSettings(crop_bottom=0.1).applied_to(PlannerConfig()).image.fov_deg == 75.0  # FOV not known: kept
    assert CORRIDOR_CONFIG.image.crop_top == CORRIDOR_CAMERA.crop_top == 0.4
    for bad in ({"crop_top": 0.6, "crop_bottom": 0.5}, {"fov_deg": -1.0}, {"crop_top": 1.0}):
        with pytest.raises(ConfigError):
            CameraSettings(**bad)
    with pytest.raises(messages.MessageError, match="crop"):
        messages.encode(messages.Image(1, 1, "camera", 2, 1, "mono8", b"\0\0", 75.0, 0.7, 0.5))


def _odometry(bus, stop: threading.Event) -> None:
    pub = bus.publisher("odom", messages.WheelOdometry)
    i = 0
    while not stop.is_set():
        i += 1
        x = 0.02 * i
        pub.put(messages.WheelOdometry(i, time.time_ns(), "odom", x, 0, 0, 0.4, 0, x, x, 0.4, 0.4))
        time.sleep(0.02)


@pytest.mark.slow
def test_teach_stores_the_cameras_crop_in_the_route(processes, bus, tmp_path):
    stop = threading.Event()
    sender = threading.Thread(target=_odometry, args=(bus, stop), daemon=True)
    sender.start()
    try:
        processes.start("camera", "--source", f"folder:{ROOT / 'tests/data/corridor/ref'}", "--loop",
                        "--rate-hz", "20", "--crop-top", "0.4", "--fov-deg", "120")
        teach = processes.start("teach", str(tmp_path / "route"))
        index = tmp_path / "route" / "keyframes.jsonl"
        assert wait_for(lambda: index.exists() and index.read_text().count("\n") >= 3, 60), processes.log_of(teach)
    finally:
        stop.set()
        sender.join(5)
    route = load_route(tmp_path / "route")
    taught = route.config.image
    assert (taught.crop_top, taught.crop_bottom, taught.fov_deg) == (0.4, 0.0, 120.0)
    assert "camera settings stored with the route" in processes.log_of(teach)
    repeat_config = PlannerConfig().replace(**route.config.image_keys())  # what `retrace repeat` does
    assert (repeat_config.image.crop_top, repeat_config.image.fov_deg) == (0.4, 120.0)
