"""The visual planner's parameters: typed, frozen, grouped by concern, with Table 1's defaults.

Defaults are the SMC paper's Table 1 (Nourizadeh, Milford & Fischer) for the image processing
system of Dall'Osto et al.: 115 × 44 images, 9 × 9 patches, NCC search ±75 px, ρ̄ = 0.1,
75° FOV, τ_s = 0.1 m, τ_θ = 5°, K_p = K_θ = 0.01, K_s = 3 (read as the search range SR,
docs/visual-planner.md §9), 0.35 m/s.

In code the parameters are grouped (``config.image.fov_deg``, ``config.corrections.heading_gain``);
outside it they are one flat table of unique keys (``fov_deg``, ``heading_gain``): a route's
manifest, the ``[planner]`` TOML table, ``--set KEY=VALUE`` and ``planner/setup`` all use the flat
keys, in the order of the groups below, so routes and recordings made before the grouping load
unchanged. Reading them from the command line and from files is outside the core
(``retrace.route.settings``).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Any


class ConfigError(ValueError):
    """An unknown key, a value of the wrong type, or an out-of-range value; says which."""


def _flat(key: str, default: Any) -> Any:
    """A field whose flat key is ``key`` (where the group's name makes the field's own shorter)."""
    return dataclasses.field(default=default, metadata={"key": key})


class _Group:
    """A group of parameters: every float finite, then the group's own checks."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ConfigError(f"{f.metadata.get('key', f.name)} = {value} is not finite")
        for ok, why in self.checks():
            if not ok:
                raise ConfigError(why)

    def checks(self) -> list[tuple[bool, str]]:
        return []


@dataclasses.dataclass(frozen=True)
class ImageConfig(_Group):
    """Image processing (Table 1): size, patches, the NCC search, the band of the frame compared."""

    width_px: int = _flat("image_width_px", 115)
    height_px: int = _flat("image_height_px", 44)
    patch_size_px: int = 9
    search_range_px: int = 75  # D: offsets −D … +D
    correlation_threshold: float = 0.1  # ρ̄
    fov_deg: float = 75.0
    crop_top: float = 0.0  # fraction of rows dropped before resizing (forward-looking band)
    crop_bottom: float = 0.0

    def checks(self) -> list[tuple[bool, str]]:
        return [
            (self.width_px >= 8 and self.height_px >= 4, "image size too small"),
            (self.patch_size_px >= 1 and self.patch_size_px % 2 == 1, "patch_size_px must be odd"),
            (self.search_range_px >= 0, "search_range_px must be ≥ 0"),
            (0 < self.fov_deg < 360, "fov_deg must be in (0, 360)"),
            (0 <= self.crop_top < 1 and 0 <= self.crop_bottom < 1 and self.crop_top + self.crop_bottom < 1,
             "crop fractions must leave rows"),
        ]


@dataclasses.dataclass(frozen=True)
class TeachConfig(_Group):
    """When teach saves a keyframe (Table 1): every τ_s metres or τ_θ degrees."""

    keyframe_distance_m: float = 0.1  # τ_s
    keyframe_angle_deg: float = 5.0  # τ_θ

    def checks(self) -> list[tuple[bool, str]]:
        return [(self.keyframe_distance_m > 0 and self.keyframe_angle_deg > 0, "keyframe thresholds must be > 0")]


@dataclasses.dataclass(frozen=True)
class CorrectionConfig(_Group):
    """The per-frame heading and along-path corrections (Table 1's gains, and retrace's gate)."""

    path_gain: float = 0.01  # K_p
    # K_θ: Table 1 gives 0.01; 0.1 here, with the innovation and gate below, measured better at
    # the simulator's 10 Hz camera (docs in corrections.py; --set heading_gain=0.01 for Table 1)
    heading_gain: float = 0.1
    heading_innovation: bool = True  # use image offset minus the offset odometry predicts
    heading_gate_deg: float = 6.5  # a heading innovation beyond this is a false match (0: no gate)
    # Each frame is compared with where odometry had the robot when the frame was taken (its stamp),
    # not with the newest odometry: a frame that reaches the planner late is judged for its own time
    image_pose_at_capture: bool = True
    # no corrections from a frame whose best ρ is below this
    min_correlation: float = _flat("correction_min_correlation", 0.2)

    def checks(self) -> list[tuple[bool, str]]:
        return [(self.heading_gate_deg >= 0, "heading_gate_deg must be ≥ 0 (0: no gate)")]


@dataclasses.dataclass(frozen=True)
class OffsetFilterConfig(_Group):
    """The offset filter (offset_filter.py): weigh each frame's innovation between a sideways offset
    and a heading error by how each has grown (the noise levels below), K_θ capping its heading gain."""

    enabled: bool = _flat("offset_filter", False)
    scene_depth_m: float = 4.0  # effective depth of the scenery (1 / mean inverse depth; sim: 3.7–4.4)
    image_noise_deg: float = 0.5  # one frame's innovation noise (1 px of 115 over 75° is 0.65°)
    skid_m_per_rt_s: float = 0.015  # sideways drift odometry does not see, per √(s moving)
    heading_drift_deg_per_rt_m: float = 0.3  # odometry heading drift per √(m driven)
    turn_drift_per_rt_rad: float = 0.1  # odometry heading drift (rad) per √(rad turned)
    initial_offset_m: float = 0.03  # sideways offset's error at the start (1σ)
    initial_heading_deg: float = 3.0  # heading's error at the start (1σ)

    def checks(self) -> list[tuple[bool, str]]:
        return [
            (self.scene_depth_m > 0 and self.image_noise_deg > 0, "scene_depth_m and image_noise_deg must be > 0"),
            (min(self.skid_m_per_rt_s, self.heading_drift_deg_per_rt_m, self.turn_drift_per_rt_rad,
                 self.initial_offset_m, self.initial_heading_deg) >= 0, "offset filter noise levels must be ≥ 0"),
        ]


@dataclasses.dataclass(frozen=True)
class InputConfig(_Group):
    """How frames are taken: a frame waits until odometry ``reorder_window_s`` past its stamp has
    come (input_order.py), so where it falls among the odometry does not depend on which arrived
    first (later is "late"); and how the gains scale with the frame rate."""

    reorder_window_s: float = 0.1
    max_waiting_frames: int = 16  # frames waiting for their odometry; the oldest beyond is skipped
    gain_rate_hz: float = 0.0  # 0: gains per frame (paper); > 0: per frame at this rate, scaled by frame interval

    def checks(self) -> list[tuple[bool, str]]:
        return [
            (0 <= self.reorder_window_s <= 2.0 and self.max_waiting_frames >= 1,
             "reorder_window_s must be in [0, 2] and max_waiting_frames ≥ 1"),
            (self.gain_rate_hz >= 0, "gain_rate_hz must be ≥ 0"),
        ]


@dataclasses.dataclass(frozen=True)
class SearchConfig(_Group):
    """Which keyframes a frame is matched with, and how the belief follows the matches."""

    neighbours: int = _flat("search_neighbours", 3)  # K_s: match 2·K_s + 3 keyframes around the next goal
    turning_ratio: float = 0.5  # segment is a turn on the spot if shorter than ratio · τ_s
    sequence_frames: int = 5  # frames whose correlations vote for the matched keyframe
    relocalisation_gain: float = 0.1  # per frame, pulls progress to a confident, distant match
    relocalisation_margin: float = 0.03  # score lead over the belief keyframe needed to pull

    def checks(self) -> list[tuple[bool, str]]:
        return [(self.neighbours >= 1, "search_neighbours must be ≥ 1"),
                (self.sequence_frames >= 1, "frame counts must be ≥ 1")]


@dataclasses.dataclass(frozen=True)
class ReferenceConfig(_Group):
    """The reference trajectory the controllers track: speeds, accelerations, look-ahead."""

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
    trail_m: float = _flat("reference_trail_m", 0.03)
    max_omega_radps: float = 2.0

    def checks(self) -> list[tuple[bool, str]]:
        return [
            (0 < self.speed_mps <= 3.0, "speed_mps must be in (0, 3]"),
            (self.turn_rate_radps > 0 and self.accel_mps2 > 0 and self.turn_accel_radps2 > 0,
             "turn rate and accelerations must be > 0"),
            (0 < self.creep_speed_mps <= self.speed_mps, "creep_speed_mps must be in (0, speed_mps]"),
            (self.lookahead_m > 0 and self.lookahead_rad > 0, "lookaheads must be > 0"),
            (0 <= self.trail_m <= 1.0, "reference_trail_m must be in [0, 1]"),
        ]


@dataclasses.dataclass(frozen=True)
class StateConfig(_Group):
    """When the planner starts, finishes (or loops) and is lost."""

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

    def checks(self) -> list[tuple[bool, str]]:
        return [(self.recover_frames >= 1, "frame counts must be ≥ 1"),
                (self.camera_timeout_s > 0 and self.lost_after_s > 0, "timeouts must be > 0")]


@dataclasses.dataclass(frozen=True)
class NearBandConfig(_Group):
    """A second depth for the offset filter: the bottom rows of the image (the ground a metre or so
    ahead) matched on their own. Near scenery shifts with a sideways offset several times as much
    as the whole view does, while a heading error shifts both alike, so each frame tells the two
    apart. The last group, so that routes taught before it keep their manifest's key order."""

    rows: int = _flat("near_band_rows", 0)  # 0: off; else the bottom rows of the planner's image
    depth_m: float = _flat("near_depth_m", 1.3)  # the band's effective depth (sim: 1.3 m)
    noise_deg: float = _flat("near_noise_deg", 2.1)  # one frame's innovation noise there (sim: 3.3 px)

    def checks(self) -> list[tuple[bool, str]]:
        return [(self.rows >= 0 and self.depth_m > 0 and self.noise_deg > 0,
                 "near_band_rows must be ≥ 0, near_depth_m and near_noise_deg > 0")]


@dataclasses.dataclass(frozen=True)
class PlannerConfig:
    """Every parameter of teach and repeat, by concern. Image keys are recorded in the route and reused."""

    image: ImageConfig = ImageConfig()
    teach: TeachConfig = TeachConfig()
    corrections: CorrectionConfig = CorrectionConfig()
    offset_filter: OffsetFilterConfig = OffsetFilterConfig()
    inputs: InputConfig = InputConfig()
    search: SearchConfig = SearchConfig()
    reference: ReferenceConfig = ReferenceConfig()
    states: StateConfig = StateConfig()
    near_band: NearBandConfig = NearBandConfig()

    @property
    def turning_distance_m(self) -> float:
        """r_turn: keyframe-to-keyframe distance under which a segment is a turn on the spot."""
        return self.search.turning_ratio * self.teach.keyframe_distance_m

    @classmethod
    def paper(cls) -> PlannerConfig:
        """Table 1 exactly, with the public code's heading correction (raw offsets, no gate)."""
        return cls().replace(heading_gain=0.01, heading_innovation=False, heading_gate_deg=0.0,
                             correction_min_correlation=0.0, image_pose_at_capture=False)

    def image_keys(self) -> dict[str, Any]:
        """The parameters that must be the same in teach and repeat (images comparable), by flat key."""
        flat = self.to_dict()
        return {k: flat[k] for k in IMAGE_KEYS}

    def to_dict(self) -> dict[str, Any]:
        """All parameters as one flat dict of unique keys, group by group (the route manifest's and
        the ``[planner]`` table's form)."""
        return {key: getattr(getattr(self, group), name) for key, (group, name, _) in FLAT_KEYS.items()}

    def replace(self, **changes: Any) -> PlannerConfig:
        """A copy with ``changes`` given by flat key (validated)."""
        return from_mapping(changes, self)


def _flat_keys() -> dict[str, tuple[str, str, Any]]:
    """flat key → (group attribute, field name, type), in the order of the groups and their fields."""
    out: dict[str, tuple[str, str, Any]] = {}
    for group in dataclasses.fields(PlannerConfig):
        cls = typing.get_type_hints(PlannerConfig)[group.name]
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            key = f.metadata.get("key", f.name)
            if key in out:
                raise TypeError(f"planner parameter key {key!r} is used twice")
            out[key] = (group.name, f.name, hints[f.name])
    return out


#: Every flat key of the planner's parameters → (group, field, type).
FLAT_KEYS = _flat_keys()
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
    """``base`` (default: the defaults) with ``values`` (flat keys; ``-`` may stand for ``_``)
    applied; an unknown key raises ConfigError unless ``ignore_unknown``."""
    base = base or PlannerConfig()
    changes: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        name = key.replace("-", "_")
        if name not in FLAT_KEYS:
            if ignore_unknown:
                continue
            raise ConfigError(f"unknown planner parameter {key!r}")
        group, field, tp = FLAT_KEYS[name]
        changes.setdefault(group, {})[field] = _coerce(name, tp, value)
    return dataclasses.replace(base, **{group: dataclasses.replace(getattr(base, group), **fields)
                                        for group, fields in changes.items()})
