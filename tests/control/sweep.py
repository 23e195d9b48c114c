"""Closed-loop sweep in the simulator's dynamics (``ssmr.step_rk4`` as the plant, no processes).

Random initial errors (up to 0.5 m and 30°), plant c1…c6 off the controller's nominal by up to
±25 % each, plant x0 anywhere in Table 1's bounds [−0.12, 0.15] m; reference trajectories: a
straight line, an arc and a figure with a turn on the spot, each at 0.35 and 0.6 m/s, each ending
with a straight run and a stop. Run as a script to print the side-by-side table.
"""

from __future__ import annotations

import dataclasses
import math
import random
import statistics
import sys

from retrace.core import ssmr
from retrace.core.control.errors import TrackingReference, TrackingState
from retrace.core.control.law import ControlLaw, make_law
from retrace.core.control.limits import CommandLimits
from retrace.core.control.smc import NOMINAL_C

DT_S = 0.02  # 50 Hz controller, references held over the step (zero-order hold)
RAMP_S = 0.5
SPEEDS_MPS = (0.35, 0.6)
KINDS = ("line", "arc", "figure")
CONVERGED_M = 0.03


def segments(kind: str, speed: float) -> list[tuple[float, float, float]]:
    """(duration s, vx, ω) pieces of a trajectory; every change is a RAMP_S linear ramp."""
    tail = [(3.0, speed, 0.0), (1.5, 0.0, 0.0)]
    if kind == "line":
        return [(8.0, speed, 0.0), *tail]
    if kind == "arc":
        return [(8.0, speed, speed / 1.0), *tail]  # 1 m radius
    if kind == "figure":  # straight, a quarter turn on the spot, straight, an arc the other way
        return [(3.0, speed, 0.0), (3.0, 0.0, 0.6), (3.0, speed, 0.0), (4.0, speed, -speed / 0.8), *tail]
    raise ValueError(kind)


def trajectory(kind: str, speed: float, dt_s: float = DT_S) -> list[TrackingReference]:
    """Samples of a unicycle reference (what a planner replaying wheel odometry produces)."""
    out: list[TrackingReference] = []
    x = y = yaw = 0.0
    v_prev, w_prev = segments(kind, speed)[0][1:]
    for duration, v_to, w_to in segments(kind, speed):
        n_ramp = max(1, round(RAMP_S / dt_s))
        changing = (v_to, w_to) != (v_prev, w_prev)
        for k in range(round(duration / dt_s)):
            f = min(1.0, (k + 1) / n_ramp) if changing else 1.0
            v, w = v_prev + (v_to - v_prev) * f, w_prev + (w_to - w_prev) * f
            a = (v_to - v_prev) / RAMP_S if f < 1.0 else 0.0
            alpha = (w_to - w_prev) / RAMP_S if f < 1.0 else 0.0
            out.append(TrackingReference(x, y, yaw, v, w, a, alpha))
            x += v * math.cos(yaw) * dt_s
            y += v * math.sin(yaw) * dt_s
            yaw += w * dt_s
        v_prev, w_prev = v_to, w_to
    return out


@dataclasses.dataclass(frozen=True)
class Case:
    """One sweep case: trajectory, initial error (body frame of the reference) and plant."""

    kind: str
    speed_mps: float
    error: tuple[float, float, float]
    c_factors: tuple[float, ...]
    x0_m: float


def cases(n: int, seed: int = 4) -> list[Case]:
    """``n`` cases cycling through every trajectory, with seeded random errors and plants."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        kind = KINDS[i % len(KINDS)]
        speed = SPEEDS_MPS[(i // len(KINDS)) % len(SPEEDS_MPS)]
        r, bearing = 0.5 * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
        error = (r * math.cos(bearing), r * math.sin(bearing), rng.uniform(-math.radians(30), math.radians(30)))
        factors = tuple(rng.uniform(0.75, 1.25) for _ in range(6))
        out.append(Case(kind, speed, error, factors, rng.uniform(-0.12, 0.15)))
    return out


@dataclasses.dataclass(frozen=True)
class Result:
    """Final distance error after the stop, mean and max distance error over the run."""

    final_m: float
    mean_m: float
    max_m: float


def simulate(law: ControlLaw, case: Case, refs: list[TrackingReference]) -> Result:
    """Run ``law`` against the plant of ``case`` along ``refs``; distance errors at the odometry point."""
    plant = NOMINAL_C.scaled(case.c_factors)  # the truth: the controller's nominal c off by ±25 %
    r0 = refs[0]
    ex, ey, eyaw = case.error
    state = ssmr.State(r0.x_m - ex, r0.y_m - ey, r0.yaw_rad - eyaw, 0.0, 0.0)
    law.reset()
    errors = []
    for ref in refs:
        seen = TrackingState(state.x_m, state.y_m, state.yaw_rad, state.vx_mps, state.omega_radps)
        cmd = law.step(seen, ref, DT_S)
        errors.append(math.hypot(ref.x_m - state.x_m, ref.y_m - state.y_m))
        state = ssmr.step_rk4(state, cmd.vx_mps, cmd.omega_radps, plant, case.x0_m, DT_S)
    last = refs[-1]
    final = math.hypot(last.x_m - state.x_m, last.y_m - state.y_m)
    return Result(final, statistics.fmean(errors), max(errors))


def run_sweep(law_kind: str, n: int = 100, seed: int = 4) -> list[tuple[Case, Result]]:
    """Every case of ``cases(n, seed)`` with a fresh ``law_kind`` law (max speed: reference + 0.3 m/s)."""
    refs = {(k, v): trajectory(k, v) for k in KINDS for v in SPEEDS_MPS}
    out = []
    for case in cases(n, seed):
        law = make_law(law_kind, CommandLimits.for_robot(case.speed_mps + 0.3, catch_up_fraction=0.0))
        out.append((case, simulate(law, case, refs[(case.kind, case.speed_mps)])))
    return out


def summary(results: list[tuple[Case, Result]]) -> dict[str, float]:
    """Convergence rate and error statistics of a sweep."""
    finals = [r.final_m for _, r in results]
    return {
        "converged": sum(f < CONVERGED_M for f in finals) / len(finals),
        "final_median_m": statistics.median(finals),
        "final_max_m": max(finals),
        "mean_error_m": statistics.fmean(r.mean_m for _, r in results),
        "max_error_m": max(r.max_m for _, r in results),
    }


def main(argv: list[str]) -> int:
    """Print the SMC/baseline table, overall and per trajectory (``--ablation``: SMC variants)."""
    if argv and argv[0] == "--ablation":
        n = int(argv[1]) if len(argv) > 1 else 100
        for label, s in run_ablation(n).items():
            print(f"{label:<36} conv {s['converged'] * 100:5.0f}%  final med {s['final_median_m']:.4f}  "
                  f"max {s['final_max_m']:.4f}  mean err {s['mean_error_m']:.4f}")
        return 0
    n = int(argv[0]) if argv else 100
    rows = {kind: run_sweep(kind, n) for kind in ("smc", "baseline")}
    print(f"{n} cases; converged = final distance error < {CONVERGED_M * 100:.0f} cm")
    print(f"{'law':<9} {'subset':<12} {'conv':>6} {'final med':>10} {'final max':>10} {'mean err':>9} {'max err':>8}")
    for kind, results in rows.items():
        subsets = {"all": results}
        for k in KINDS:
            for v in SPEEDS_MPS:
                subsets[f"{k}@{v}"] = [(c, r) for c, r in results if c.kind == k and c.speed_mps == v]
        for label, sub in subsets.items():
            s = summary(sub)
            print(f"{kind:<9} {label:<12} {s['converged'] * 100:5.0f}% {s['final_median_m']:10.4f} "
                  f"{s['final_max_m']:10.4f} {s['mean_error_m']:9.4f} {s['max_error_m']:8.3f}")
    return 0



def simulate_on_terrain(law: ControlLaw, case: Case, refs: list[TrackingReference], terrain_name: str,
                        seed: int) -> Result:
    """Like :func:`simulate`, with the simulator's slipping robot as the plant; the controller is
    given the true pose and body velocities (as if perfectly localised), so slip, skid and ICR
    variation act on it as unmodelled disturbances."""
    from retrace.sim.robot import STEP_S, SimulatedRobot

    r0 = refs[0]
    ex, ey, eyaw = case.error
    robot = SimulatedRobot(terrain_name, seed, start_pose=(r0.x_m - ex, r0.y_m - ey, r0.yaw_rad - eyaw),
                           x0_m=case.x0_m, params=NOMINAL_C.scaled(case.c_factors))
    law.reset()
    substeps = round(DT_S / STEP_S)
    errors = []
    truth = robot.ground_truth()
    for ref in refs:
        seen = TrackingState(truth.x_m, truth.y_m, truth.yaw_rad, truth.vx_mps, truth.omega_radps)
        cmd = law.step(seen, ref, DT_S)
        errors.append(math.hypot(ref.x_m - truth.x_m, ref.y_m - truth.y_m))
        for _ in range(substeps):
            truth = robot.step(cmd.vx_mps, cmd.omega_radps, STEP_S)
    last = refs[-1]
    final = math.hypot(last.x_m - truth.x_m, last.y_m - truth.y_m)
    return Result(final, statistics.fmean(errors), max(errors))


def run_terrain_sweep(law_kind: str, terrain_name: str, n: int = 12, seed: int = 9) -> list[tuple[Case, Result]]:
    """``n`` cases of :func:`cases` on ``terrain_name``."""
    refs = {(k, v): trajectory(k, v) for k in KINDS for v in SPEEDS_MPS}
    out = []
    for i, case in enumerate(cases(n, seed)):
        law = make_law(law_kind, CommandLimits.for_robot(case.speed_mps + 0.3, catch_up_fraction=0.0))
        out.append((case, simulate_on_terrain(law, case, refs[(case.kind, case.speed_mps)], terrain_name, i)))
    return out


#: The paper's printed law and each decision of ``retrace.core.control.smc`` switched on in turn.
ABLATION = {
    "printed (d=0, k−φ̄, no integrator)": {"control_point_m": 0.0, "ki1": 0.0, "ki2": 0.0,
                                           "printed_bound_sign": True},
    "k+φ̄ only": {"control_point_m": 0.0, "ki1": 0.0, "ki2": 0.0},
    "k+φ̄, integrators": {"control_point_m": 0.0},
    "k+φ̄, control point 0.25 m": {"ki1": 0.0, "ki2": 0.0},
    "retrace default (all three)": {},
}


def run_ablation(n: int = 100, seed: int = 4) -> dict[str, dict[str, float]]:
    """Sweep summaries of the SMC variants in :data:`ABLATION`."""
    import dataclasses as dc

    from retrace.core.control.law import SmcLaw
    from retrace.core.control.smc import SmcParams

    refs = {(k, v): trajectory(k, v) for k in KINDS for v in SPEEDS_MPS}
    out = {}
    for label, changes in ABLATION.items():
        params = dc.replace(SmcParams(), **changes)
        results = []
        for case in cases(n, seed):
            law = SmcLaw(CommandLimits.for_robot(case.speed_mps + 0.3, catch_up_fraction=0.0), params)
            results.append((case, simulate(law, case, refs[(case.kind, case.speed_mps)])))
        out[label] = summary(results)
    return out


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
