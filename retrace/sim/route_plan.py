"""Planned routes for scripted teach drives: straights, arcs and turns on the spot, expanded
into a dense sequence of poses. Pure functions; the plan is data a user can write in TOML.

The built-in route (≥ 40 m) runs counter-clockwise around the default world's hall loop: a
straight, an S-bend, corners of 1 m radius, two turns on the spot facing a wall and back, and
a second pass over the start.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np


@dataclasses.dataclass(frozen=True)
class Segment:
    """One piece of a plan: ``straight`` (length_m), ``arc`` (radius_m, angle_deg, + = left) or
    ``turn`` (angle_deg on the spot, + = left)."""

    kind: str
    length_m: float = 0.0
    radius_m: float = 0.0
    angle_deg: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.length_m, self.radius_m, self.angle_deg)):
            raise ValueError("segment values must be finite numbers")
        if self.kind not in ("straight", "arc", "turn"):
            raise ValueError(f"segment kind {self.kind!r} not straight, arc or turn")
        if self.kind == "straight" and self.length_m <= 0:
            raise ValueError("a straight needs a positive length_m")
        if self.kind == "arc" and (self.radius_m <= 0 or self.angle_deg == 0):
            raise ValueError("an arc needs a positive radius_m and a non-zero angle_deg")
        if self.kind == "turn" and self.angle_deg == 0:
            raise ValueError("a turn needs a non-zero angle_deg")


@dataclasses.dataclass(frozen=True)
class RoutePlan:
    """A start pose and the segments driven from it."""

    start_x_m: float
    start_y_m: float
    start_yaw_rad: float
    segments: tuple[Segment, ...]

    @property
    def length_m(self) -> float:
        """Distance travelled along the plan (turns on the spot add nothing)."""
        return sum(s.length_m if s.kind == "straight" else
                   abs(math.radians(s.angle_deg)) * s.radius_m if s.kind == "arc" else 0.0
                   for s in self.segments)


@dataclasses.dataclass(frozen=True)
class PlannedPath:
    """Dense poses of a plan; ``turning`` marks samples of a turn on the spot."""

    x_m: np.ndarray
    y_m: np.ndarray
    yaw_rad: np.ndarray
    turning: np.ndarray
    #: Index of the plan segment each sample ends (−1 for the start), so that two turns on the
    #: spot in a row (−90° then +90°) stay two turns and do not merge into none.
    segment: np.ndarray


def expand(plan: RoutePlan, step_m: float = 0.02, step_rad: float = math.radians(2.0)) -> PlannedPath:
    """Sample the plan every ``step_m`` of travel (and every ``step_rad`` of an on-spot turn)."""
    x, y, yaw = plan.start_x_m, plan.start_y_m, plan.start_yaw_rad
    xs, ys, yaws, turning, segment = [x], [y], [yaw], [False], [-1]
    for k, seg in enumerate(plan.segments):
        start = len(xs)
        if seg.kind == "straight":
            n = max(1, math.ceil(seg.length_m / step_m))
            for _ in range(n):
                x += seg.length_m / n * math.cos(yaw)
                y += seg.length_m / n * math.sin(yaw)
                xs.append(x), ys.append(y), yaws.append(yaw), turning.append(False)
        elif seg.kind == "arc":
            angle = math.radians(seg.angle_deg)
            n = max(1, math.ceil(abs(angle) * seg.radius_m / step_m))
            sign = 1.0 if angle > 0 else -1.0
            cx, cy = x - sign * seg.radius_m * math.sin(yaw), y + sign * seg.radius_m * math.cos(yaw)
            for _ in range(n):
                yaw += angle / n
                x, y = cx + sign * seg.radius_m * math.sin(yaw), cy - sign * seg.radius_m * math.cos(yaw)
                xs.append(x), ys.append(y), yaws.append(yaw), turning.append(False)
        else:
            angle = math.radians(seg.angle_deg)
            n = max(1, math.ceil(abs(angle) / step_rad))
            for _ in range(n):
                yaw += angle / n
                xs.append(x), ys.append(y), yaws.append(yaw), turning.append(True)
        segment += [k] * (len(xs) - start)
    return PlannedPath(np.array(xs), np.array(ys), np.array(yaws), np.array(turning), np.array(segment))


def builtin_route() -> RoutePlan:
    """The demo's route in the default world: 40.3 m, counter-clockwise, one lap and a bit."""
    s, a, t = "straight", "arc", "turn"
    return RoutePlan(2.0, 1.5, 0.0, (
        Segment(s, length_m=3.0),
        Segment(a, radius_m=3.0, angle_deg=15), Segment(a, radius_m=3.0, angle_deg=-30),
        Segment(a, radius_m=3.0, angle_deg=15),
        Segment(s, length_m=3.4),
        Segment(a, radius_m=1.0, angle_deg=90),
        Segment(s, length_m=5.0),
        Segment(a, radius_m=1.0, angle_deg=90),
        Segment(s, length_m=4.5),
        Segment(t, angle_deg=-90), Segment(t, angle_deg=90),
        Segment(s, length_m=4.5),
        Segment(a, radius_m=1.0, angle_deg=90),
        Segment(s, length_m=5.0),
        Segment(a, radius_m=1.0, angle_deg=90),
        Segment(s, length_m=5.5),
    ))


def scaled(plan: RoutePlan, length_m: float) -> RoutePlan:
    """The same plan stretched to ``length_m``: every straight and arc radius scaled, angles kept."""
    if plan.length_m <= 0 or length_m <= 0:
        raise ValueError(f"cannot scale a {plan.length_m:.2f} m plan to {length_m:.2f} m")
    factor = length_m / plan.length_m
    return dataclasses.replace(plan, segments=tuple(
        dataclasses.replace(s, length_m=s.length_m * factor, radius_m=s.radius_m * factor) for s in plan.segments))


def short_route() -> RoutePlan:
    """A short route for end-to-end tests (5.3 m: straights, a curve and turns on the spot)."""
    s, a, t = "straight", "arc", "turn"
    return RoutePlan(2.0, 1.5, 0.0, (
        Segment(s, length_m=2.5), Segment(t, angle_deg=-45), Segment(t, angle_deg=45),
        Segment(s, length_m=1.5), Segment(a, radius_m=1.5, angle_deg=30), Segment(s, length_m=0.5),
    ))


#: A longer plan is a typo (the simulated worlds are tens of metres across).
MAX_PLAN_LENGTH_M = 5000.0


def load_route_plan(path: str | Path) -> RoutePlan:
    """Read a plan from TOML: ``start = [x, y, yaw_deg]`` and ``[[segment]]`` tables; ValueError
    with a one-line reason for a file that cannot be read or is not a usable plan."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the route plan ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: not a TOML route plan ({exc})") from None
    try:
        x, y, yaw_deg = (float(v) for v in data["start"])
        segments = tuple(Segment(**{k: (float(v) if k != "kind" else v) for k, v in seg.items()})
                         for seg in data["segment"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: not a route plan ({exc})") from None
    if not all(math.isfinite(v) for v in (x, y, yaw_deg)):
        raise ValueError(f"{path}: not a route plan (start must be finite numbers)")
    plan = RoutePlan(x, y, math.radians(yaw_deg), segments)
    if not segments or not 0 < plan.length_m <= MAX_PLAN_LENGTH_M:
        raise ValueError(f"{path}: not a route plan (it is {plan.length_m:.1f} m long; "
                         f"0 to {MAX_PLAN_LENGTH_M:.0f} m allowed)")
    return plan


#: The route plans that have a name (``--route builtin`` or ``--route short``); anything else is a file.
NAMED_PLANS = {"builtin": builtin_route, "short": short_route}


def plan_from_name(name: str) -> RoutePlan:
    """The route plan called ``name`` (builtin, short) or read from the TOML file ``name``."""
    named = NAMED_PLANS.get(name)
    return named() if named is not None else load_route_plan(name)
