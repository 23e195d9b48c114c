"""Camera messages → numpy frames, with real OpenCV decoding for JPEG."""

from __future__ import annotations

import cv2
import numpy as np

from retrace import messages
from retrace.core.planner_config import CameraSettings


class FrameError(ValueError):
    """A camera message whose pixels cannot be used; says why."""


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


def encode_frame(frame: np.ndarray, seq: int, stamp_ns: int, encoding: str = "bgr8",
                 frame_id: str = "camera") -> messages.Image:
    """A grey or BGR frame → an Image message (``mono8``, ``bgr8`` or ``jpeg``)."""
    height, width = frame.shape[:2]
    if encoding == "jpeg":
        ok, data = cv2.imencode(".jpg", frame)
        if not ok:
            raise FrameError("frame cannot be JPEG-encoded")
        payload = data.tobytes()
    elif encoding == "mono8":
        payload = np.ascontiguousarray(frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY),
                                       dtype=np.uint8).tobytes()
    elif encoding == "bgr8":
        payload = np.ascontiguousarray(frame if frame.ndim == 3 else cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR),
                                       dtype=np.uint8).tobytes()
    else:
        raise FrameError(f"unsupported encoding {encoding!r}")
    return messages.Image(seq, stamp_ns, frame_id, width, height, encoding, payload)


def camera_settings(image: messages.Image) -> CameraSettings:
    """The settings the camera sent with a frame (crop band, field of view)."""
    return CameraSettings(image.fov_deg, image.crop_top, image.crop_bottom)


def says_anything(settings: CameraSettings) -> bool:
    """Whether a camera gave any setting (older cameras and recordings send none)."""
    return settings != CameraSettings()
