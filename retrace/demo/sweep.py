"""`retrace eval`: the paper's experiments as a sweep over controller × commanded speed ×
terrain × seed, plus the planner sensitivity analysis (Section V: K_p, K_θ = 0.005, K_s = 2,
τs = 0.2 m, τθ = 10°), each run through the full process pipeline of the demo. A route is
taught once per (terrain, seed, teach parameters) and repeated by every case that shares it.
``retrace eval --compare ARGS`` instead repeats each seed's route with the defaults (A) and with
the planner arguments ARGS (B), and reports the paired differences (core/metrics/comparison.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from retrace.core.metrics.comparison import PairedDifference, compare_runs
from retrace.core.metrics.report import RunReport, aggregate, to_jsonable
from retrace.demo.evaluation import evaluate_demo
from retrace.demo.figures import sweep_figure
from retrace.demo.health import RunHealth
from retrace.demo.pipeline import DemoOptions, repeat, teach
from retrace.demo.table import format_table, ratio_lines
from retrace.processes.planner.repeat import build_parser as build_repeat_parser
from retrace.route.settings import config_from_args
from retrace.sim.terrain import DEMO_TERRAINS


@dataclasses.dataclass(frozen=True)
class EvalCase:
    """One repeat run of the sweep."""

    group: str
    controller: str
    speed_mps: float
    terrain: str
    seed: int
    planner_args: tuple[str, ...] = ()
    teach_args: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """Row label of the table (the case without its seed)."""
        return f"{self.group}: {self.controller} {self.terrain} {self.speed_mps} m/s"

    @property
    def slug(self) -> str:
        """A folder-safe name of the case, seed included."""
        base = "-".join([self.group, self.controller, self.terrain, f"{self.speed_mps:g}", f"s{self.seed}"])
        return base.replace(" ", "_").replace("=", "").replace(",", "")


#: Sensitivity variants: (name, planner overrides, teach overrides) — one changed at a time.
SENSITIVITY: tuple[tuple[str, tuple[str, ...], tuple[str, ...]], ...] = (
    ("planner=Table 1", ("--paper",), ()),  # K_θ = 0.01, raw offsets, no gate
    ("K_p=0.005", ("--set", "path_gain=0.005"), ()),
    ("K_theta=0.005", ("--set", "heading_gain=0.005"), ()),
    ("K_s=2", ("--set", "search_neighbours=2"), ()),
    ("tau_s=0.2", (), ("--set", "keyframe_distance_m=0.2")),
    ("tau_theta=10", (), ("--set", "keyframe_angle_deg=10")),
)


def paper_cases(seeds: list[int], sensitivity: bool = True) -> list[EvalCase]:
    """SMC and baseline × 0.35, 0.6 m/s × indoor, wet grass, harsh wet grass × seeds; then the
    sensitivity runs."""
    cases = [EvalCase("main", c, v, t, s) for t in DEMO_TERRAINS for v in (0.35, 0.6)
             for c in ("smc", "baseline") for s in seeds]
    if sensitivity:
        cases += [EvalCase(f"sensitivity {name}", "smc", 0.35, "indoor", s, p, te)
                  for name, p, te in SENSITIVITY for s in seeds]
    return cases


#: Groups of the two settings of ``retrace eval --compare``.
COMPARE_A, COMPARE_B = "A", "B"


def compare_cases(seeds: list[int], controller: str, terrain: str, speed_mps: float,
                  planner_args: tuple[str, ...]) -> list[EvalCase]:
    """Per seed: the defaults (A), then ``planner_args`` (B), on one teach of that seed."""
    if not planner_args:
        raise ValueError("--compare needs planner arguments for B, e.g. '--set heading_gain=0.05'")
    check_planner_args(planner_args)
    return [case for s in seeds for case in (EvalCase(COMPARE_A, controller, speed_mps, terrain, s),
                                             EvalCase(COMPARE_B, controller, speed_mps, terrain, s, planner_args))]


def check_planner_args(planner_args: tuple[str, ...]) -> None:
    """Raise ValueError (ConfigError) now if ``retrace repeat`` would refuse ``planner_args``,
    rather than after the first teach: unknown options, unknown keys, bad values."""
    parser = build_repeat_parser()
    parser.exit_on_error = False
    try:
        args, rest = parser.parse_known_args(["route", *planner_args])
    except argparse.ArgumentError as exc:
        raise ValueError(f"planner arguments {' '.join(planner_args)!r}: {exc}") from None
    if rest:
        raise ValueError(f"not planner arguments: {' '.join(rest)}")
    config_from_args(args)


def comparison_of(runs: list[dict[str, Any]]) -> dict[str, PairedDifference] | None:
    """The paired differences B − A of a ``--compare`` sweep's runs (None if it is not one)."""
    if not runs:
        return None
    arms: dict[str, dict[int, dict[str, Any]]] = {COMPARE_A: {}, COMPARE_B: {}}
    for run in runs:
        group = run["case"]["group"]
        if group not in arms:
            return None
        if "scalars" in run:
            arms[group][int(run["case"]["seed"])] = run["scalars"]
    return compare_runs(arms[COMPARE_A], arms[COMPARE_B])


def cases_of(results_json: Path) -> list[EvalCase]:
    """The cases of a finished sweep, in its order, from its ``eval.json``."""
    runs = json.loads(results_json.read_text())["runs"]
    return [EvalCase(**{k: tuple(v) if isinstance(v, list) else v for k, v in run["case"].items()}) for run in runs]


def run_sweep(cases: list[EvalCase], out_dir: Path, rate: float, route: str,
              progress: Callable[[str], None], reevaluate: bool = False) -> dict[str, Any]:
    """Run every case; return the JSON-able results with one aggregate per table row.

    ``reevaluate``: run nothing; evaluate the teach and repeat recordings a sweep of these
    cases left in ``out_dir`` again, with the metrics code of today.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    taught: dict[tuple[str, int, tuple[str, ...]], tuple[Path, list[int]]] = {}
    taught_health: dict[tuple[str, int, tuple[str, ...]], RunHealth] = {}
    reports: dict[str, list[RunReport]] = {}
    runs: list[dict[str, Any]] = []
    from retrace.route.format import load_route

    for i, case in enumerate(cases):
        key = (case.terrain, case.seed, case.teach_args)
        teach_dir = out_dir / "teach" / f"{case.terrain}-s{case.seed}-{len(taught)}"
        opts = DemoOptions(terrain=case.terrain, speed_mps=case.speed_mps, controller=case.controller, rate=rate,
                           seed=case.seed, route=route, run_dir=teach_dir, planner_args=case.planner_args,
                           teach_args=case.teach_args)
        if reevaluate and key not in taught and not (teach_dir / "route").is_dir():
            runs.append(_not_run(case))
            continue  # an interrupted sweep that never taught this route
        if key not in taught:
            if not reevaluate:
                progress(f"[{i + 1}/{len(cases)}] teaching {case.terrain} seed {case.seed} {' '.join(case.teach_args)}")
                teach_dir.mkdir(parents=True, exist_ok=True)
                taught_health[key] = teach(opts, teach_dir / "route", progress).health
            taught[key] = (teach_dir, [k.stamp_ns for k in load_route(teach_dir / "route").keyframes])
        teach_dir, stamps = taught[key]
        case_dir = out_dir / case.slug
        if reevaluate and not case_dir.is_dir():
            runs.append(_not_run(case))
            continue  # an interrupted sweep that did not reach this run
        case_dir.mkdir(parents=True, exist_ok=True)
        opts = dataclasses.replace(opts, run_dir=case_dir)
        progress(f"[{i + 1}/{len(cases)}] {'evaluating' if reevaluate else 'repeating'} {case.label} seed {case.seed}")
        entry: dict[str, Any] = {"case": dataclasses.asdict(case), "label": case.label}
        try:
            health: RunHealth | None = None
            if reevaluate:
                recording, finished = case_dir / "repeat.mcap", None
                if not recording.is_file():
                    raise FileNotFoundError(f"{recording} is not there (the run failed)")
            else:
                outcome = repeat(opts, teach_dir / "route", progress)
                recording, finished, health = outcome.recording, outcome.finished, outcome.health
                if health.problems:
                    progress(f"    health flagged: {'; '.join(health.problems)}")
            result = evaluate_demo(teach_dir / "teach.mcap", recording, case_dir / "figure4.png",
                                   case.label, case.seed, stamps)
            reports.setdefault(case.label, []).append(result.report)
            entry.update(finished=finished, succeeded=result.report.succeeded,
                         scalars=to_jsonable(result.report.scalars()))
            if health is not None:
                entry["health"] = health.to_dict()
                if key in taught_health:
                    entry["teach_health"] = taught_health[key].to_dict()
        except Exception as exc:  # a crashed run is a result (a failure), not the end of the sweep
            progress(f"    run failed: {exc}")
            entry.update(finished=False, succeeded=False, error=str(exc))
        runs.append(entry)
    rows = [(label, aggregate(rs)) for label, rs in reports.items()]
    figure = sweep_figure(out_dir / "eval.png", rows) if rows else None
    table = "\n".join([format_table(rows), *ratio_lines(rows)]) if rows else "(no completed runs)"
    not_run = [run for run in runs if run.get("not_run")]
    if not_run:
        table += (f"\nNot run (the sweep was interrupted): {len(not_run)} of {len(runs)} runs, "
                  f"{len({run['label'] for run in not_run})} rows ({not_run[0]['label']} seed "
                  f"{not_run[0]['case']['seed']} onwards)")
    return {"rows": rows, "runs": runs, "table": table + "\n" + health_lines(runs),
            "figure": None if figure is None else str(figure)}


def _not_run(case: EvalCase) -> dict[str, Any]:
    """The entry of a run an interrupted sweep never reached."""
    return {"case": dataclasses.asdict(case), "label": case.label, "not_run": True}


def health_lines(runs: list[dict[str, Any]]) -> str:
    """Under the table: the sweep's pace and lag, and every run whose health is flagged."""
    healths = [run["health"] for run in runs if "health" in run]
    if not healths:
        return ""
    rtfs = [h["real_time_factor"] for h in healths if h.get("real_time_factor")]
    lags = [h["command_lag_ms"][1] for h in healths if h.get("command_lag_ms")]
    lines = [f"Run health: {len(healths)} repeats, real-time factor {min(rtfs, default=0):.2f}–"
             f"{max(rtfs, default=0):.2f}×, odometry → command lag p99 ≤ {max(lags, default=0):.0f} ms of sim time, "
             f"{sum(h['watchdog_trips'] for h in healths)} watchdog trips, "
             f"{sum(h['stale_commands_refused'] for h in healths)} stale commands refused, "
             f"{sum(h['frames_skipped'] + h['frames_dropped'] for h in healths)} frames not taken."]
    for run in runs:
        problems = run.get("health", {}).get("problems")
        if problems:
            lines.append(f"  FLAGGED {run['label']} seed {run['case']['seed']}: {'; '.join(problems)}")
    return "\n".join(lines)


def write_results(path: Path, results: dict[str, Any]) -> None:
    """The whole sweep as JSON."""
    path.write_text(json.dumps(to_jsonable(results), indent=2, default=str))
