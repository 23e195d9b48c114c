"""Planar poses (x, y, θ) as tuples: composition, inverse, relative pose (docs/visual-planner.md §1)."""

from __future__ import annotations

import math

from retrace.core.angles import wrap_angle

Pose = tuple[float, float, float]


def compose(a: Pose, b: Pose) -> Pose:
    """a ∘ b: b expressed in a's frame, taken to a's parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap_angle(a[2] + b[2]))


def inverse(a: Pose) -> Pose:
    """a⁻¹."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], wrap_angle(-a[2]))


def relative(a: Pose, b: Pose) -> Pose:
    """a⁻¹ ∘ b: b in a's frame."""
    return compose(inverse(a), b)


def distance(a: Pose, b: Pose) -> float:
    """Distance between the positions of two poses."""
    return math.hypot(b[0] - a[0], b[1] - a[1])


def frame_in(parent_pose: Pose, child_pose: Pose) -> Pose:
    """The child frame's origin in the parent frame, from one pose seen in both (e.g. the ``odom``
    frame in ``world`` from a ground-truth pose and the odometry at the same stamp)."""
    return compose(parent_pose, inverse(child_pose))
