"""Per-terrain slip and skid layers (docs/ssmr-model-and-sim.md §7) and the terrain map of a world.

The dynamics of eq. (2) give the velocities the wheels see (vx, ω); the layers here turn them
into the true body motion: longitudinal slip ratio s (OU, §7.1), lateral skid v_skid (OU, §7.2),
ICR variation x_ICR (§7.3) and yaw-rate loss χ (§7.4). All layers are exact OU discretisations,
so any step is stable. With :data:`NO_SLIP` every layer is off and the truth is eq. (1).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

#: Bounds of the ICR offset (the paper's x̂0 bound, Table 1), metres.
X_ICR_MIN_M, X_ICR_MAX_M = -0.12, 0.15
#: Slip-ratio clip keeping the simulation controllable (§7.1).
SLIP_MAX = 0.6


@dataclasses.dataclass(frozen=True)
class TerrainParams:
    """One row of the terrain table (§7.6). σ_* are stationary standard deviations."""

    name: str
    slip_mean: float        # s̄
    slip_std: float         # σ_s
    slip_tau_s: float       # T_s
    skid_std_mps: float     # σ_skid
    skid_tau_s: float       # T_skid
    yaw_loss: float         # χ ≥ 1 (ω_true = ω/χ)
    icr_std_m: float        # σ_icr
    icr_tau_s: float = 1.0
    skid_mean_mps: float = 0.0  # side-slope bias k_slope·sin(slope)
    k_icr_s2_per_rad: float = 0.05  # x_ICR shift per vx·ω (§7.3)


#: Every layer off: the true motion is exactly the paper's eq. (1) with the plant's x0.
NO_SLIP = TerrainParams("none", 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, k_icr_s2_per_rad=0.0)

#: The terrain table of docs/ssmr-model-and-sim.md §7.6, with indoor and wet grass calibrated to the
#: teach drift the paper measured with RTK ground truth (Section V-B): 0.502 m indoors and 0.904 m
#: on wet grass over its 44 m route. Measured by retrace.demo.teach_drift on the built-in route
#: scaled to 44 m (mean over seeds; figures in the README). The rest are design defaults.
TERRAINS: dict[str, TerrainParams] = {
    "none": NO_SLIP,
    "hard-floor": TerrainParams("hard-floor", 0.01, 0.005, 2.0, 0.005, 0.5, 1.00, 0.005),
    # carpet, where the paper's indoor runs were: χ = 1.015 instead of the table's 1.05 (both
    # design values) gives the paper's 0.50 m; the heading error of χ is most of the drift
    "indoor": TerrainParams("indoor", 0.02, 0.01, 2.0, 0.01, 0.5, 1.015, 0.01),
    "dry-grass": TerrainParams("dry-grass", 0.07, 0.03, 1.5, 0.03, 0.5, 1.15, 0.02),
    "gravel": TerrainParams("gravel", 0.10, 0.04, 1.0, 0.05, 0.5, 1.20, 0.03),
    # wet grass: the paper's "25 % slippage and 100 mm/s skidding" (literature figures it cites)
    # are the peaks over a drive, not the means; χ = 1.02, since the table's 1.30 alone would
    # turn the odometry's heading by (χ − 1)·360° = 108° over the route's loop
    "wet-grass": TerrainParams("wet-grass", 0.05, 0.05, 1.0, 0.022, 0.2, 1.02, 0.04),
    # the table's wet grass (25 % mean slip, σ_skid 0.1 m/s, χ 1.30) as a stress test, with
    # T_skid = 0.02 s (bump-driven jitter): with the table's 0.5 s every repeat was lost
    "wet-grass-harsh": TerrainParams("wet-grass-harsh", 0.25, 0.08, 1.0, 0.10, 0.02, 1.30, 0.04),
}
TERRAINS["carpet"] = dataclasses.replace(TERRAINS["indoor"], name="carpet")
#: The terrains of `retrace demo` and `retrace eval`: the paper's two, then the stress test.
DEMO_TERRAINS = ("indoor", "wet-grass", "wet-grass-harsh")


def terrain(name: str) -> TerrainParams:
    """The table row called ``name`` (ValueError listing the known names otherwise)."""
    try:
        return TERRAINS[name]
    except KeyError:
        raise ValueError(f"unknown terrain {name!r}; known: {', '.join(sorted(TERRAINS))}") from None


@dataclasses.dataclass(frozen=True)
class TerrainPatch:
    """An axis-aligned rectangle of the world with its own terrain."""

    terrain: str
    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float

    def contains(self, x_m: float, y_m: float) -> bool:
        """True if (x, y) lies inside the rectangle."""
        return self.x_min_m <= x_m < self.x_max_m and self.y_min_m <= y_m < self.y_max_m


@dataclasses.dataclass(frozen=True)
class TerrainMap:
    """A default terrain plus rectangular patches; the last patch containing a point wins."""

    default: str = "indoor"
    patches: tuple[TerrainPatch, ...] = ()

    def __post_init__(self) -> None:
        for name in (self.default, *(p.terrain for p in self.patches)):
            terrain(name)  # fail early on a typo in a world file

    def at(self, x_m: float, y_m: float) -> TerrainParams:
        """Terrain parameters under the point (x, y)."""
        for patch in reversed(self.patches):
            if patch.contains(x_m, y_m):
                return terrain(patch.terrain)
        return terrain(self.default)


def ou_step(value: float, mean: float, std: float, tau_s: float, dt_s: float, xi: float) -> float:
    """Exact OU update over ``dt_s`` with stationary std ``std`` and unit normal ``xi`` (§7.1)."""
    a = math.exp(-dt_s / tau_s)
    return mean + a * (value - mean) + std * math.sqrt(1.0 - a * a) * xi


def motion_gate(vx_mps: float, omega_radps: float) -> float:
    """g = min(1, |vx|/0.1 + |ω|/0.5): a robot standing still does not skid (§7.2)."""
    return min(1.0, abs(vx_mps) / 0.1 + abs(omega_radps) / 0.5)


@dataclasses.dataclass
class SlipState:
    """The slip layers' random states: slip ratio s, skid velocity, ICR noise η."""

    slip: float = 0.0
    skid_mps: float = 0.0
    icr_noise_m: float = 0.0

    def advance(self, params: TerrainParams, dt_s: float, xi: Sequence[float]) -> None:
        """One exact OU step of each layer with unit normals ``xi`` = (ξ_s, ξ_skid, ξ_icr)."""
        self.slip = min(SLIP_MAX, max(0.0, ou_step(self.slip, params.slip_mean, params.slip_std,
                                                   params.slip_tau_s, dt_s, xi[0])))
        self.skid_mps = ou_step(self.skid_mps, params.skid_mean_mps, params.skid_std_mps,
                                params.skid_tau_s, dt_s, xi[1])
        self.icr_noise_m = ou_step(self.icr_noise_m, 0.0, params.icr_std_m, params.icr_tau_s,
                                   dt_s, xi[2])


def true_body_velocity(
    vx_mps: float, omega_radps: float, params: TerrainParams, slip: SlipState, x0_m: float
) -> tuple[float, float, float, float]:
    """What the terrain makes of the wheels' (vx, ω): ``(vx_true, ω_true, x_ICR, skid)``.

    vx_true = (1 − s)·vx (§7.1), ω_true = ω/χ (§7.4), x_ICR = clip(x0 + k_icr·vx·ω + η) (§7.3),
    and the skid term g·v_skid that adds to the lateral velocity v_y = −x_ICR·ω_true (§7.2).
    """
    vx_true = (1.0 - slip.slip) * vx_mps
    omega_true = omega_radps / params.yaw_loss
    x_icr = min(X_ICR_MAX_M, max(X_ICR_MIN_M,
                                 x0_m + params.k_icr_s2_per_rad * vx_mps * omega_radps + slip.icr_noise_m))
    return vx_true, omega_true, x_icr, motion_gate(vx_mps, omega_radps) * slip.skid_mps
