"""Turn a captured frame into an ``Image`` payload: resize (area), colour conversion, JPEG."""

from __future__ import annotations

import cv2
import numpy as np


class FrameError(ValueError):
    """A frame that cannot be encoded (wrong shape or dtype, encoder failure)."""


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
    raise FrameError(f"unknown encoding {encoding!r} (mono8, bgr8, jpeg)")
