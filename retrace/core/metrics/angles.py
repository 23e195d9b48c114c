"""Angle wrapping for arrays (docs/metrics.md §1: wrap maps to (−π, π])."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap_rad(angle_rad: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped to (−π, π] (π stays π, −π becomes π)."""
    a = np.asarray(angle_rad, dtype=float)
    wrapped = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return wrapped
