"""The one frame codec: numpy frames ↔ ``Image`` payloads (``mono8``, ``bgr8``, OpenCV JPEG),
resizing by area, and the camera settings a frame carries."""

from __future__ import annotations

import cv2
import numpy as np

from retrace import messages
from retrace.core.planner_config import CameraSettings

ENCODINGS = ("mono8", "bgr8", "jpeg")
#: A camera that says nothing about its crop band or field of view.
NO_SETTINGS = CameraSettings()


class FrameError(ValueError):
    """A frame that cannot be encoded, or a message whose pixels cannot be used; says why."""


def to_size(frame: np.ndarray, width: int, height: int) -> np.ndarray:
    """``frame`` resized to width×height with area averaging (OpenCV INTER_AREA)."""
    if frame.shape[1] == width and frame.shape[0] == height:
        return frame
    return cv2.resize(frame, (width, height), interpolation=cv2.INTER_AREA)


def encode_frame(frame: np.ndarray, encoding: str, jpeg_quality: int = 90) -> bytes:
    """Bytes of ``frame`` (H×W grey or H×W×3 BGR uint8) as ``mono8``, ``bgr8`` or ``jpeg``."""
    if frame.dtype != np.uint8 or frame.ndim not in (2, 3) or (frame.ndim == 3 and frame.shape[2] != 3):
        raise FrameError(f"frame must be H×W or H×W×3 uint8, got {frame.shape} {frame.dtype}")
    if encoding == "mono8":
        grey = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        return np.ascontiguousarray(grey).tobytes()
    if encoding == "bgr8":
        bgr = frame if frame.ndim == 3 else cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        return np.ascontiguousarray(bgr).tobytes()
    if encoding == "jpeg":
        ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
        if not ok:
            raise FrameError("JPEG encoding failed")
        return buf.tobytes()
    raise FrameError(f"unknown encoding {encoding!r} ({', '.join(ENCODINGS)})")


def image_message(frame: np.ndarray, seq: int, stamp_ns: int, encoding: str = "bgr8", frame_id: str = "camera",
                  settings: CameraSettings = NO_SETTINGS, jpeg_quality: int = 90) -> messages.Image:
    """A grey or BGR frame as an Image message, with the camera's settings."""
    height, width = frame.shape[:2]
    return messages.Image(seq, stamp_ns, frame_id, width, height, encoding, encode_frame(frame, encoding, jpeg_quality),
                          settings.fov_deg, settings.crop_top, settings.crop_bottom)


def decode_frame(image: messages.Image) -> np.ndarray:
    """mono8 → H×W, bgr8 → H×W×3, jpeg → decoded by OpenCV (grey or BGR), checked against width × height."""
    if image.encoding == "mono8":
        return np.frombuffer(image.data, np.uint8).reshape(image.height, image.width)
    if image.encoding == "bgr8":
        return np.frombuffer(image.data, np.uint8).reshape(image.height, image.width, 3)
    if image.encoding == "jpeg":
        frame = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_UNCHANGED)
        if frame is None:
            raise FrameError(f"JPEG of {len(image.data)} B does not decode")
        if (frame.shape[1], frame.shape[0]) != (image.width, image.height):
            raise FrameError(f"JPEG decodes to {frame.shape[1]}x{frame.shape[0]}, "
                             f"message says {image.width}x{image.height}")
        return frame
    raise FrameError(f"unsupported encoding {image.encoding!r}")


def camera_settings(image: messages.Image) -> CameraSettings:
    """The settings the camera sent with a frame (crop band, field of view)."""
    return CameraSettings(image.fov_deg, image.crop_top, image.crop_bottom)


def says_anything(settings: CameraSettings) -> bool:
    """Whether a camera gave any setting (older cameras and recordings send none)."""
    return settings != NO_SETTINGS
