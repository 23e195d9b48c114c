"""Where frames come from: the simulator's renderer, an OpenCV device, a video file, an image folder.

Each source's ``grab(now_ns)`` returns ``(frame, stamp_ns)`` or None when no frame is available
(no ground truth yet, a device read failed, the folder or video has ended). Sim frames carry the
ground truth's stamp (the pose they were rendered from); real frames the capture time.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from retrace import messages
from retrace.bus.session import Latest
from retrace.sim.appearance import Appearance
from retrace.sim.renderer import CameraParams, render
from retrace.sim.world import World

log = logging.getLogger("retrace.camera")
IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm", ".tif", ".tiff", ".webp"}


class FrameSource(Protocol):
    """Anything that yields frames."""

    def grab(self, now_ns: int) -> tuple[np.ndarray, int] | None:
        """The next frame and its stamp, or None."""
        ...

    def close(self) -> None:
        """Release the device or file."""
        ...


class SimSource:
    """Renders the world from the newest ground-truth pose."""

    def __init__(self, world: World, camera: CameraParams, appearance: Appearance,
                 truth: Latest[messages.GroundTruth]) -> None:
        self.world, self.camera, self.appearance, self.truth = world, camera, appearance, truth
        self._last: messages.GroundTruth | None = None
        self._index = 0

    def grab(self, now_ns: int) -> tuple[np.ndarray, int] | None:
        """Render from the newest pose (None before the first ground truth)."""
        newest = self.truth.take()
        if newest is not None:
            self._last = newest
        if self._last is None:
            return None
        return self.render(self._last), self._last.stamp_ns

    def wait_truth(self, min_stamp_ns: int, timeout_s: float) -> messages.GroundTruth | None:
        """The newest ground truth once one stamped ``min_stamp_ns`` or later has come (None if
        none came within ``timeout_s``): what the simulator showed at a frame's time."""
        if self._last is not None and self._last.stamp_ns >= min_stamp_ns:
            return self._last
        newest = self.truth.take(timeout_s)
        if newest is not None:
            self._last = newest
        return self._last if self._last is not None and self._last.stamp_ns >= min_stamp_ns else None

    def render(self, gt: messages.GroundTruth) -> np.ndarray:
        """The frame the camera sees from ground truth ``gt`` (the next frame's appearance)."""
        frame_appearance = self.appearance.frame(self._index, gt.stamp_ns / 1e9)
        self._index += 1
        return render(self.world, (gt.x_m, gt.y_m, gt.yaw_rad), self.camera, frame_appearance)

    def close(self) -> None:
        """Nothing to release."""


class CaptureSource:
    """An OpenCV ``VideoCapture``: a device index or a video file."""

    def __init__(self, target: int | str, loop: bool = False) -> None:
        self.target, self.loop = target, loop
        self.capture = cv2.VideoCapture(target)
        if not self.capture.isOpened():
            raise OSError(f"cannot open video source {target!r}")
        if isinstance(target, int):
            # A device filling its buffer queue faster than we read would hand out frames several
            # periods old; one buffer keeps the newest (backends without the property ignore it).
            self.capture.set(cv2.CAP_PROP_BUFFERSIZE, 1)

    def grab(self, now_ns: int) -> tuple[np.ndarray, int] | None:
        """The next decoded frame (a video rewinds at its end if ``loop``)."""
        ok, frame = self.capture.read()
        if not ok and self.loop and isinstance(self.target, str):
            self.capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
            ok, frame = self.capture.read()
        if not ok or frame is None:
            return None
        return frame, now_ns

    def close(self) -> None:
        """Release the capture."""
        self.capture.release()


class FolderSource:
    """The images of a folder in name order (unreadable files are counted and skipped)."""

    def __init__(self, folder: str | Path, loop: bool = False) -> None:
        self.paths = sorted(p for p in Path(folder).iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.paths:
            raise OSError(f"no images in {folder}")
        self.loop = loop
        self._i = 0
        self.skipped = 0

    def grab(self, now_ns: int) -> tuple[np.ndarray, int] | None:
        """The next image of the folder."""
        while True:
            if self._i >= len(self.paths):
                if not self.loop:
                    return None
                self._i = 0
            path = self.paths[self._i]
            self._i += 1
            frame = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if frame is not None and frame.dtype == np.uint8 and (frame.ndim == 2 or frame.shape[2] in (3, 4)):
                return (frame[:, :, :3] if frame.ndim == 3 else frame), now_ns
            self.skipped += 1
            log.warning("skipping unreadable image %s", path)
            if self.skipped >= len(self.paths):
                return None

    def close(self) -> None:
        """Nothing to release."""


def parse_source(spec: str) -> tuple[str, str]:
    """Split ``sim``, ``device:N``, ``folder:PATH``, ``video:PATH`` into (kind, argument)."""
    kind, _, arg = spec.partition(":")
    if kind == "sim" and not arg:
        return kind, ""
    if kind in ("device", "folder", "video") and arg:
        if kind == "device" and not arg.isdigit():
            raise ValueError(f"device index must be a number: {spec!r}")
        return kind, arg
    raise ValueError(f"source {spec!r}: use sim, device:N, folder:PATH or video:PATH")
