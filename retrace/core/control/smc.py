"""The paper's sliding-mode controller (Section III-B, eqs. 6–14, Table 1) as a pure function.

``smc_step(state, reference, params, memory, dt)`` returns the velocity references (vx_r, ω_r)
of eq. (9) and the next controller memory; it reads no clock and holds no state of its own.

Where the printed equations are ambiguous or misbehave in simulation, five choices (each a
parameter of :class:`SmcParams`; docs/smc.md says why, with the measurements):

1. the surfaces act on a control point ``control_point_m`` ahead of the odometry point, so the
   lever arm of ω_r has the sign the paper's denominator assumes (docs/smc.md §1);
2. the singularity-free denominator x̂0^min − |ε1| in eqs. (10) and (12)/(13) (docs/smc.md §2);
3. switching gains that grow with the uncertainty bound, K̄ = k + φ̄ (eq. 12 prints k − φ̄, which
   contradicts the reaching condition; ``printed_bound_sign`` runs the printed form)
   (docs/smc.md §3);
4. a clamped integrator inside the boundary layer (``ki1``, ``ki2``), so that a plant off by
   ±25 % leaves no steady offset (docs/smc.md §4);
5. during turns on the spot the sideways error is left to the next straight
   (``turn_in_place_heading``), so the control point's equilibria do not stop the turn short
   (docs/smc.md §5).

``ki1 = ki2 = 0``, ``control_point_m = 0``, ``printed_bound_sign=True`` and
``turn_in_place_heading=False`` give the printed law.
"""

from __future__ import annotations

import dataclasses
import math

from retrace.core.control.errors import BodyErrors, TrackingReference, TrackingState, body_errors
from retrace.core.ssmr import DynamicParams

#: Controller nominal c1…c6: the simulator plant's (P3-DX with laser, docs/ssmr-model-and-sim.md §4)
#: deliberately perturbed within the ±25 % the design tolerates (docs/ssmr-model-and-sim.md §4 "design defaults").
NOMINAL_C = DynamicParams(c1=0.2604 * 1.15, c2=0.2509 * 0.85, c3=-0.0005 * 1.25, c4=0.9965 * 0.90,
                          c5=0.0026 * 0.80, c6=1.0768 * 1.10)


@dataclasses.dataclass(frozen=True)
class SmcParams:
    """Table 1 of the paper (x0, x̂0 bounds, λ, k, τ), nominal c, and the choices of the module doc."""

    c: DynamicParams = NOMINAL_C
    x0_m: float = 0.05  # Table 1
    x0_min_m: float = -0.12  # Table 1, x̂0^min
    x0_max_m: float = 0.15  # Table 1, x̂0^max
    lambda1: float = 1.2  # Table 1
    lambda2: float = 2.6
    k1: float = 16.5
    k2: float = 20.5
    tau1: float = 2.5
    tau2: float = 3.5
    uncertainty: float = 0.25  # ±25 % of c1…c6 for φ̄ (eq. 12)
    control_point_m: float = 0.25  # decision 1
    ki1: float = 2.0  # decision 4, 1/s
    ki2: float = 1.0
    printed_bound_sign: bool = False  # decision 3
    turn_in_place_heading: bool = True  # decision 5

    #: Names that ``retrace control set`` may change (c1…c6 included) and their valid ranges.
    TUNABLE = ("x0_m", "x0_min_m", "x0_max_m", "lambda1", "lambda2", "k1", "k2", "tau1", "tau2",
               "uncertainty", "control_point_m", "ki1", "ki2", "c1", "c2", "c3", "c4", "c5", "c6")

    def validate(self) -> None:
        """Raise ValueError with the reason if the parameters cannot give a working controller."""
        values = {**dataclasses.asdict(self), **dataclasses.asdict(self.c)}
        for name in self.TUNABLE:
            if not math.isfinite(float(values[name])):
                raise ValueError(f"{name}={values[name]} is not finite")
        for name in ("lambda1", "lambda2", "k1", "k2", "tau1", "tau2", "c1", "c2", "c4", "c6"):
            if values[name] <= 0:
                raise ValueError(f"{name}={values[name]} must be positive")
        for name in ("ki1", "ki2", "control_point_m"):
            if values[name] < 0:
                raise ValueError(f"{name}={values[name]} must not be negative")
        if not 0 <= self.uncertainty < 1:
            raise ValueError(f"uncertainty={self.uncertainty} must be in [0, 1)")
        if not self.x0_min_m <= self.x0_m <= self.x0_max_m:
            raise ValueError(f"x0_m={self.x0_m} outside [x0_min_m, x0_max_m]=[{self.x0_min_m}, {self.x0_max_m}]")
        if self.x0_min_m - self.control_point_m >= 0:
            raise ValueError("x0_min_m − control_point_m must be negative (denominator of eqs. 10, 12)")
        if self.control_point_m > 1.0 or max(abs(self.x0_min_m), abs(self.x0_max_m)) > 1.0:
            raise ValueError("control_point_m and x0 bounds must be within 1 m")

    def updated(self, changes: dict[str, float]) -> SmcParams:
        """A validated copy with ``changes`` applied (names from TUNABLE); ValueError otherwise."""
        unknown = sorted(set(changes) - set(self.TUNABLE))
        if unknown:
            raise ValueError(f"unknown SMC gain(s) {unknown}; known: {', '.join(self.TUNABLE)}")
        c_changes = {k: float(v) for k, v in changes.items() if k.startswith("c") and k[1:].isdigit()}
        own = {k: float(v) for k, v in changes.items() if k not in c_changes}
        new = dataclasses.replace(self, c=dataclasses.replace(self.c, **c_changes), **own)
        new.validate()
        return new

    def as_dict(self) -> dict[str, float]:
        """Every tunable value by name."""
        values = {**dataclasses.asdict(self), **dataclasses.asdict(self.c)}
        return {name: float(values[name]) for name in self.TUNABLE}


@dataclasses.dataclass(frozen=True)
class SmcMemory:
    """The boundary-layer integrators σ1, σ2 of decision 4 (zero = the printed law's state)."""

    sigma1: float = 0.0
    sigma2: float = 0.0


@dataclasses.dataclass(frozen=True)
class SmcOutput:
    """The references of eq. (9) and the quantities behind them (for logs and tests)."""

    vx_ref_mps: float
    omega_ref_radps: float
    errors: BodyErrors
    s1: float
    s2: float
    phi1: float
    phi2: float


def sat(x: float) -> float:
    """Eq. (14): x inside [−1, 1], its sign outside."""
    return max(-1.0, min(1.0, x))


def sliding_surfaces(err: BodyErrors, lambda1: float, lambda2: float) -> tuple[float, float]:
    """Eq. (6): s_i = λ_i·ε_i + ε̇_i."""
    return lambda1 * err.e1_m + err.e1_dot_mps, lambda2 * err.e2_m + err.e2_dot_mps


def phi_terms(
    err: BodyErrors, state: TrackingState, ref: TrackingReference, c: DynamicParams, x0_m: float,
    lambda1: float, lambda2: float,
) -> tuple[float, float]:
    """Eq. (8): φ1, φ2, the parts of ṡ1, ṡ2 (eq. 7) that do not depend on the inputs."""
    e1, e2, e3 = err.e1_m, err.e2_m, err.e3_rad
    vx, w = state.vx_mps, state.omega_radps
    vd, wd, ad, alpha_d = ref.vx_mps, ref.omega_radps, ref.ax_mps2, ref.alpha_radps2
    c3e, s3e = math.cos(e3), math.sin(e3)
    omega_drift = -(c.c5 / c.c2) * vx * w - (c.c6 / c.c2) * w  # eq. (2), ω̇ without the input
    phi1 = (
        omega_drift * e2
        + w * (-w * e1 + vd * s3e - wd * x0_m * c3e + w * x0_m + lambda1 * e2)
        - lambda1 * vx
        + (-(c.c3 / c.c1) * w * w + (c.c4 / c.c1) * vx)
        + vd * (-(wd - w) * s3e + lambda1 * c3e)
        + ad * c3e
        + alpha_d * x0_m * s3e
        + wd * (x0_m * (wd - w) * c3e + lambda1 * x0_m * s3e)
    )
    phi2 = (
        -w * (w * e2 + vd * c3e + wd * x0_m * s3e - vx)
        + (x0_m - e1) * omega_drift
        + ad * s3e
        + (wd - w) * vd * c3e
        - alpha_d * x0_m * c3e
        + (wd - w) * wd * x0_m * s3e
        + lambda2 * ((x0_m - e1) * w + vd * s3e - wd * x0_m * c3e)
    )
    return phi1, phi2


def phi_bounds(
    err: BodyErrors, state: TrackingState, c: DynamicParams, x0_m: float, uncertainty: float
) -> tuple[float, float]:
    """φ̄1, φ̄2 (eq. 12): bounds of |φ_i(c) − φ_i(ĉ)| when each c_i is off by ±``uncertainty``.

    φ depends on c only through ratios c_a/c_b, each off by a factor in [(1−u)/(1+u), (1+u)/(1−u)];
    each term's deviation is bounded at that interval's farther end, and the bounds add up.
    """
    u = uncertainty
    f = max(1 - (1 - u) / (1 + u), (1 + u) / (1 - u) - 1)
    vx, w, e1, e2 = state.vx_mps, state.omega_radps, err.e1_m, err.e2_m
    drift = abs(c.c5 / c.c2 * vx * w) + abs(c.c6 / c.c2 * w)
    bound1 = f * (drift * abs(e2) + abs(c.c3 / c.c1 * w * w) + abs(c.c4 / c.c1 * vx))
    bound2 = f * abs(x0_m - e1) * drift
    return bound1, bound2


def _without_lateral_offset(state: TrackingState, ref: TrackingReference) -> TrackingReference:
    """The reference moved along the robot's lateral axis onto it (decision 5): ε2 = 0."""
    c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    e2 = -s * (ref.x_m - state.x_m) + c * (ref.y_m - state.y_m)
    return dataclasses.replace(ref, x_m=ref.x_m + s * e2, y_m=ref.y_m - c * e2)


def _ahead(x_m: float, y_m: float, yaw_rad: float, d_m: float) -> tuple[float, float]:
    return x_m + d_m * math.cos(yaw_rad), y_m + d_m * math.sin(yaw_rad)


def smc_step(
    state: TrackingState, ref: TrackingReference, p: SmcParams, memory: SmcMemory, dt_s: float
) -> tuple[SmcOutput, SmcMemory]:
    """One control step: eqs. (4)–(13) at the control point; the next memory (decision 4)."""
    if p.turn_in_place_heading and ref.vx_mps == 0.0 and not ref.stop:
        ref = _without_lateral_offset(state, ref)  # decision 5
    d = p.control_point_m
    if d:
        state = TrackingState(*_ahead(state.x_m, state.y_m, state.yaw_rad, d), state.yaw_rad, state.vx_mps,
                              state.omega_radps)
        ref = TrackingReference(*_ahead(ref.x_m, ref.y_m, ref.yaw_rad, d), ref.yaw_rad, ref.vx_mps,
                                ref.omega_radps, ref.ax_mps2, ref.alpha_radps2, ref.stop)
    x0, x0_min = p.x0_m - d, p.x0_min_m - d
    c = p.c
    err = body_errors(state, ref, x0)  # eqs. (4)-(5)
    s1, s2 = sliding_surfaces(err, p.lambda1, p.lambda2)  # eq. (6)
    phi1, phi2 = phi_terms(err, state, ref, c, x0, p.lambda1, p.lambda2)  # eq. (8)
    bound1, bound2 = phi_bounds(err, state, c, x0, p.uncertainty)  # eq. (12), φ̄_i
    denominator = x0_min - abs(err.e1_m)  # singularity-free (paper, after eq. 19); < 0

    sigma1, sigma2 = memory.sigma1, memory.sigma2  # decision 4: integrate inside the layer only
    if abs(s1) < p.tau1:
        sigma1 = sat(sigma1 + p.ki1 * (s1 / p.tau1) * dt_s)
    if abs(s2) < p.tau2:
        sigma2 = sat(sigma2 + p.ki2 * (s2 / p.tau2) * dt_s)

    gain2 = (p.k2 - bound2) if p.printed_bound_sign else (p.k2 + bound2)
    omega_eq = -c.c2 * phi2 / denominator  # eq. (10)
    omega_sw = -(c.c2 / denominator) * gain2 * (sat(s2 / p.tau2) + sigma2)  # eq. (13)
    omega_ref = omega_eq + omega_sw  # eq. (9)
    v_eq = c.c1 * (phi1 + err.e2_m * omega_ref / c.c2)  # eq. (10)
    coupling = abs(err.e2_m * omega_sw) / c.c2
    if p.printed_bound_sign:
        v_sw = -c.c1 * (bound1 + coupling - p.k1) * (sat(s1 / p.tau1) + sigma1)  # eq. (13) as printed
    else:
        v_sw = c.c1 * (p.k1 + bound1 + coupling) * (sat(s1 / p.tau1) + sigma1)
    out = SmcOutput(v_eq + v_sw, omega_ref, err, s1, s2, phi1, phi2)
    return out, SmcMemory(sigma1, sigma2)
