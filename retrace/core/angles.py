"""The one angle wrap of retrace: into [−π, π) (π itself becomes −π), for a float or an array."""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray


@overload
def wrap_angle(angle_rad: float) -> float: ...
@overload
def wrap_angle(angle_rad: ArrayLike) -> NDArray[np.float64]: ...
def wrap_angle(angle_rad: float | ArrayLike) -> float | NDArray[np.float64]:
    """``angle_rad`` wrapped to [−π, π): a float for a number, an array for anything else."""
    if isinstance(angle_rad, int | float):
        return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi
    return (np.asarray(angle_rad, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi
