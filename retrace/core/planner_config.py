"""The visual planner's parameters in one typed, frozen dataclass with Table 1's defaults.

Defaults are the SMC paper's Table 1 (Nourizadeh, Milford & Fischer) for the image processing
system of Dall'Osto et al.: 115 × 44 images, 9 × 9 patches, NCC search ±75 px, ρ̄ = 0.1,
75° FOV, τ_s = 0.1 m, τ_θ = 5°, K_p = K_θ = 0.01, K_s = 3 (read as the search range SR,
docs/visual-planner.md §9), 0.35 m/s. Overrides come from a TOML file (a ``[planner]``
table or top-level keys) and from ``--set key=value`` on the command line, in that order.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tomllib
import typing
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """An unknown key, a value of the wrong type, or an out-of-range value; says which."""


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """Every parameter of teach and repeat. Image keys are recorded in the route and reused."""

    # Image processing (Table 1)
    image_width_px: int = 115
    image_height_px: int = 44
    patch_size_px: int = 9
    search_range_px: int = 75  # D: offsets −D … +D
    correlation_threshold: float = 0.1  # ρ̄
    fov_deg: float = 75.0
    crop_top: float = 0.0  # fraction of rows dropped before resizing (forward-looking band)
    crop_bottom: float = 0.0
    # Teach (Table 1)
    keyframe_distance_m: float = 0.1  # τ_s
    keyframe_angle_deg: float = 5.0  # τ_θ
    # Repeat corrections (Table 1; per camera frame)
    path_gain: float = 0.01  # K_p
    # K_θ: Table 1 gives 0.01; 0.1 here, with the innovation and gate below, measured better at
    # the simulator's 10 Hz camera (docs in corrections.py; --set heading_gain=0.01 for Table 1)
    heading_gain: float = 0.1
    heading_innovation: bool = True  # use image offset minus the offset odometry predicts
    heading_gate_deg: float = 6.5  # a heading innovation beyond this is a false match (0: no gate)
    # Each frame is compared with where odometry had the robot when the frame was taken (its stamp),
    # not with the newest odometry: a frame that reaches the planner late is judged for its own time
    image_pose_at_capture: bool = True
    correction_min_correlation: float = 0.2  # no corrections from a frame whose best ρ is below
    # Offset filter (offset_filter.py): weigh each frame's innovation between a sideways offset and
    # a heading error by how each has grown (the noise levels below), K_θ capping its heading gain
    offset_filter: bool = False
    scene_depth_m: float = 4.0  # effective depth of the scenery (1 / mean inverse depth; sim: 3.7–4.4)
    image_noise_deg: float = 0.5  # one frame's innovation noise (1 px of 115 over 75° is 0.65°)
    skid_m_per_rt_s: float = 0.015  # sideways drift odometry does not see, per √(s moving)
    heading_drift_deg_per_rt_m: float = 0.3  # odometry heading drift per √(m driven)
    turn_drift_per_rt_rad: float = 0.1  # odometry heading drift (rad) per √(rad turned)
    initial_offset_m: float = 0.03  # sideways offset's error at the start (1σ)
    initial_heading_deg: float = 3.0  # heading's error at the start (1σ)
    # Inputs: a frame is taken once odometry this long past its stamp has come (input_order.py), so
    # where it falls among the odometry does not depend on which arrived first; later is "late"
    reorder_window_s: float = 0.1
    max_waiting_frames: int = 16  # frames waiting for their odometry; the oldest beyond is skipped
    gain_rate_hz: float = 0.0  # 0: gains per frame (paper); > 0: per frame at this rate, scaled by frame interval
    search_neighbours: int = 3  # K_s: match 2·K_s + 3 keyframes around the next goal
    turning_ratio: float = 0.5  # segment is a turn on the spot if shorter than ratio · τ_s
    sequence_frames: int = 5  # frames whose correlations vote for the matched keyframe
    relocalisation_gain: float = 0.1  # per frame, pulls progress to a confident, distant match
    relocalisation_margin: float = 0.03  # score lead over the belief keyframe needed to pull
    # Reference trajectory
    speed_mps: float = 0.35
    turn_rate_radps: float = 0.5
    turn_accel_radps2: float = 1.0
    accel_mps2: float = 0.5
    creep_speed_mps: float = 0.03
    lookahead_m: float = 0.15
    lookahead_rad: float = 0.3
    # How far the reference may be behind the robot on driving segments (m). Held at the robot
    # (0), it is pushed forward by every forward jump of the robot's believed position (image
    # corrections, odometry noise) and never back, so it runs ahead of the robot on average
    reference_trail_m: float = 0.03
    max_omega_radps: float = 2.0
    # Start, end, lost
    global_localisation: bool = True
    min_init_correlation: float = 0.0
    loop: bool = False
    lost_correlation: float = 0.2  # below this (best in window) images do not match (smooth noise ≈ 0.15)
    lost_after_s: float = 3.0
    recover_frames: int = 5  # consecutive matching frames that end an image/camera ``lost``
    camera_timeout_s: float = 2.0
    max_path_deviation_m: float = 1.0
    max_odometry_speed_mps: float = 5.0  # faster implied motion between messages is rejected
    finish_tolerance_m: float = 0.05

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ConfigError(f"{f.name} = {value} is not finite")
        checks = [
            (self.image_width_px >= 8 and self.image_height_px >= 4, "image size too small"),
            (self.patch_size_px >= 1 and self.patch_size_px % 2 == 1, "patch_size_px must be odd"),
            (self.search_range_px >= 0, "search_range_px must be ≥ 0"),
            (0 < self.fov_deg < 360, "fov_deg must be in (0, 360)"),
            (0 <= self.crop_top < 1 and 0 <= self.crop_bottom < 1 and self.crop_top + self.crop_bottom < 1,
             "crop fractions must leave rows"),
            (self.keyframe_distance_m > 0 and self.keyframe_angle_deg > 0, "keyframe thresholds must be > 0"),
            (self.search_neighbours >= 1, "search_neighbours must be ≥ 1"),
            (self.gain_rate_hz >= 0, "gain_rate_hz must be ≥ 0"),
            (self.heading_gate_deg >= 0, "heading_gate_deg must be ≥ 0 (0: no gate)"),
            (self.scene_depth_m > 0 and self.image_noise_deg > 0, "scene_depth_m and image_noise_deg must be > 0"),
            (min(self.skid_m_per_rt_s, self.heading_drift_deg_per_rt_m, self.turn_drift_per_rt_rad,
                 self.initial_offset_m, self.initial_heading_deg) >= 0, "offset filter noise levels must be ≥ 0"),
            (self.sequence_frames >= 1 and self.recover_frames >= 1, "frame counts must be ≥ 1"),
            (0 <= self.reorder_window_s <= 2.0 and self.max_waiting_frames >= 1,
             "reorder_window_s must be in [0, 2] and max_waiting_frames ≥ 1"),
            (0 < self.speed_mps <= 3.0, "speed_mps must be in (0, 3]"),
            (self.turn_rate_radps > 0 and self.accel_mps2 > 0 and self.turn_accel_radps2 > 0,
             "turn rate and accelerations must be > 0"),
            (0 < self.creep_speed_mps <= self.speed_mps, "creep_speed_mps must be in (0, speed_mps]"),
            (self.lookahead_m > 0 and self.lookahead_rad > 0, "lookaheads must be > 0"),
            (0 <= self.reference_trail_m <= 1.0, "reference_trail_m must be in [0, 1]"),
            (self.camera_timeout_s > 0 and self.lost_after_s > 0, "timeouts must be > 0"),
        ]
        for ok, why in checks:
            if not ok:
                raise ConfigError(why)

    @property
    def turning_distance_m(self) -> float:
        """r_turn: keyframe-to-keyframe distance under which a segment is a turn on the spot."""
        return self.turning_ratio * self.keyframe_distance_m

    @classmethod
    def paper(cls) -> PlannerConfig:
        """Table 1 exactly, with the public code's heading correction (raw offsets, no gate)."""
        return cls(heading_gain=0.01, heading_innovation=False, heading_gate_deg=0.0,
                   correction_min_correlation=0.0, image_pose_at_capture=False)

    def image_keys(self) -> dict[str, Any]:
        """The parameters that must be the same in teach and repeat (images comparable)."""
        return {k: getattr(self, k) for k in IMAGE_KEYS}

    def to_dict(self) -> dict[str, Any]:
        """All parameters as a plain dict (for the route manifest)."""
        return dataclasses.asdict(self)

    def replace(self, **changes: Any) -> PlannerConfig:
        """A copy with ``changes`` (validated)."""
        return from_mapping(changes, self)


IMAGE_KEYS = ("image_width_px", "image_height_px", "patch_size_px", "crop_top", "crop_bottom", "fov_deg")


@dataclasses.dataclass(frozen=True)
class CameraSettings:
    """What a camera says about its frames: the band the planner should compare (fractions of the
    rows dropped at the top and bottom, e.g. a fisheye's rim and ceiling) and its horizontal field
    of view. ``retrace camera --crop-top/--crop-bottom/--fov-deg`` sends them with every frame,
    teach stores them in the route and repeat uses the route's."""

    fov_deg: float = 0.0  # 0: not known (the planner's fov_deg stands)
    crop_top: float = 0.0
    crop_bottom: float = 0.0

    def __post_init__(self) -> None:
        if not (0 <= self.crop_top < 1 and 0 <= self.crop_bottom < 1 and self.crop_top + self.crop_bottom < 1):
            raise ConfigError("camera crop fractions must be in [0, 1) and leave rows")
        if not (math.isfinite(self.fov_deg) and 0 <= self.fov_deg < 360):
            raise ConfigError("camera fov_deg must be in [0, 360) (0: not known)")

    def applied_to(self, config: PlannerConfig) -> PlannerConfig:
        """``config`` with this camera's crop, and its FOV where known."""
        fov = {"fov_deg": self.fov_deg} if self.fov_deg > 0 else {}
        return config.replace(crop_top=self.crop_top, crop_bottom=self.crop_bottom, **fov)


def _coerce(name: str, tp: Any, value: Any) -> Any:
    """Convert a TOML/CLI value to the field's type, strictly."""
    if tp is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "1", "yes", "on", "false", "0", "no", "off"):
            return value.lower() in ("true", "1", "yes", "on")
        raise ConfigError(f"{name}: expected true/false, got {value!r}")
    if tp is int:
        if isinstance(value, bool):
            raise ConfigError(f"{name}: expected an integer, got {value!r}")
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str):
            try:
                return int(value)
            except ValueError:
                pass
        raise ConfigError(f"{name}: expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, bool):
            raise ConfigError(f"{name}: expected a number, got {value!r}")
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{name}: expected a number, got {value!r}") from None
    raise ConfigError(f"{name}: unsupported type {tp}")


def from_mapping(values: dict[str, Any], base: PlannerConfig | None = None,
                 ignore_unknown: bool = False) -> PlannerConfig:
    """``base`` (default: the defaults) with ``values`` applied; unknown keys raise ConfigError."""
    base = base or PlannerConfig()
    hints = typing.get_type_hints(PlannerConfig)
    changes: dict[str, Any] = {}
    for key, value in values.items():
        name = key.replace("-", "_")
        if name not in hints:
            if ignore_unknown:
                continue
            raise ConfigError(f"unknown planner parameter {key!r}")
        changes[name] = _coerce(name, hints[name], value)
    return dataclasses.replace(base, **changes)


def load_toml(path: str | Path, base: PlannerConfig | None = None) -> PlannerConfig:
    """Parameters from a TOML file: a ``[planner]`` table, or top-level keys."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read planner config {path}: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"planner config {path} is not TOML: {exc}") from None
    table = data.get("planner", data)
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [planner] must be a table")
    return from_mapping(table, base)


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config FILE`` and repeatable ``--set KEY=VALUE`` (plus ``--speed`` for the common one)."""
    group = parser.add_argument_group("planner parameters (Table 1 defaults but K_θ, see --paper)")
    group.add_argument("--config", default=None, metavar="FILE", help="TOML file of planner parameters")
    group.add_argument("--paper", action="store_true",
                       help="start from Table 1 exactly (K_θ = 0.01, raw image offsets, no gate)")
    group.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override one parameter, e.g. --set heading_gain=0.005 (repeatable)")
    group.add_argument("--speed", type=float, default=None, metavar="MPS",
                       help="commanded speed along the route (default 0.35 m/s)")


def config_from_args(args: argparse.Namespace, base: PlannerConfig | None = None) -> PlannerConfig:
    """Defaults (or Table 1 with ``--paper``) ← TOML file ← ``--set`` ← ``--speed``."""
    config = base or PlannerConfig()
    if getattr(args, "paper", False):
        config = PlannerConfig.paper()
    if getattr(args, "config", None):
        config = load_toml(args.config, config)
    pairs: dict[str, str] = {}
    for item in getattr(args, "set", []) or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--set needs KEY=VALUE, got {item!r}")
        pairs[key.strip()] = value.strip()
    config = from_mapping(pairs, config)
    if getattr(args, "speed", None) is not None:
        config = from_mapping({"speed_mps": args.speed}, config)
    return config
