"""``retrace eval``: the paper's evaluation as a sweep — SMC and baseline × 0.35 and 0.6 m/s ×
indoor, wet grass and harsh wet grass (a stress test) × seeds, and the planner sensitivity
analysis — through the full process pipeline; prints one table, writes one summary figure
(OUT/eval.png), a Figure-4 per run and a JSON of everything. ``--compare ARGS`` runs an A/B
instead: each seed's route repeated with the defaults and with the planner arguments ARGS,
reported as paired differences.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from retrace.core.metrics.comparison import format_comparison
from retrace.demo.sweep import COMPARE_B, cases_of, compare_cases, comparison_of, paper_cases, run_sweep, write_results
from retrace.jackal.kinematics import MAX_SPEED_MPS
from retrace.processes.teach_drive.node import route_plan
from retrace.runtime import interrupts
from retrace.runtime.arguments import ArgumentParser, float_up_to, non_negative_float, output_folder, output_path
from retrace.runtime.help_text import plain
from retrace.sim.terrain import DEMO_TERRAINS


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace eval``."""
    parser = ArgumentParser(prog="retrace eval", description=plain(__doc__))
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="seeds (default 1 2 3)")
    parser.add_argument("--rate", type=non_negative_float, default=0.0,
                        help="the fastest the simulation may run, × real time (default 0: as fast as the "
                             "pipeline keeps up; results do not depend on it)")
    parser.add_argument("--route", default="builtin", type=route_plan, help="builtin, short, or a route plan TOML")
    parser.add_argument("--no-sensitivity", action="store_true", help="skip the sensitivity analysis")
    parser.add_argument("--out", default=None, type=output_folder, help="output folder (default runs/eval-<time>)")
    parser.add_argument("--json", default=None, metavar="PATH", type=output_path,
                        help="JSON path (default OUT/eval.json)")
    compare = parser.add_argument_group("A/B of a planner change (instead of the paper's sweep)")
    compare.add_argument("--compare", default=None, metavar="ARGS",
                         help="planner arguments of B, e.g. '--set heading_gain=0.05'; A is the defaults")
    compare.add_argument("--controller", default="smc", choices=("smc", "baseline"), help="default smc")
    compare.add_argument("--terrain", default="indoor", choices=DEMO_TERRAINS, help="default indoor")
    compare.add_argument("--speed", type=float_up_to(MAX_SPEED_MPS, "m/s"), default=0.35,
                         help="commanded speed, m/s (default 0.35)")
    parser.add_argument("--reevaluate", default=None, metavar="OUT",
                        help="run nothing: evaluate the recordings of the sweep in OUT again (after a "
                             "metrics change); rewrites OUT/eval.json and OUT/eval.png. A sweep that was "
                             "interrupted (no eval.json) gives the runs it finished, with --seeds naming its sweep")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the sweep and print its table."""
    args = build_parser().parse_args(argv)
    interrupts.install()
    out = Path(args.reevaluate or args.out or f"runs/eval-{time.strftime('%Y%m%d-%H%M%S')}")
    t0 = time.monotonic()

    def progress(line: str) -> None:
        print(f"[{time.monotonic() - t0:7.1f} s] {line}", file=sys.stderr, flush=True)

    if args.reevaluate and not (out / "eval.json").exists() and out.is_dir():
        # an interrupted sweep: its cases are the ones --seeds gives; those it did not reach are "not run"
        cases = paper_cases(args.seeds, sensitivity=not args.no_sensitivity)
        progress(f"{out} has no eval.json (an interrupted sweep): its runs of the sweep over seeds "
                 f"{' '.join(map(str, args.seeds))} evaluated, the others listed as not run")
    elif args.reevaluate:
        try:
            cases = cases_of(out / "eval.json")
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print(f"retrace eval: {out / 'eval.json'} is not a sweep's results: {exc}", file=sys.stderr)
            return 1
        progress(f"{len(cases)} runs of {out}, evaluated again")
    elif args.compare is not None:
        try:
            cases = compare_cases(args.seeds, args.controller, args.terrain, args.speed,
                                  tuple(shlex.split(args.compare)))
        except ValueError as exc:
            print(f"retrace eval: {exc}", file=sys.stderr)
            return 2
        progress(f"A/B over seeds {' '.join(map(str, args.seeds))}: {len(cases)} runs into {out}")
    else:
        cases = paper_cases(args.seeds, sensitivity=not args.no_sensitivity)
        progress(f"{len(cases)} runs into {out}")
    results = run_sweep(cases, out, args.rate, args.route, progress, reevaluate=bool(args.reevaluate))
    print(results["table"])
    comparison = comparison_of(results["runs"])
    if comparison is not None:
        b_args = next((" ".join(c.planner_args) for c in cases if c.group == COMPARE_B), "")
        print("\n" + format_comparison(comparison, "defaults", b_args))
        results["comparison"] = comparison
    json_path = Path(args.json) if args.json else out / "eval.json"
    write_results(json_path, results)
    if results.get("figure"):
        print(f"\nfigure: {results['figure']}")
    print(f"json: {json_path}")
    return 0
