"""``retrace demo``: teach a built-in route in simulation and repeat it with the SMC, every part
its own process; print a table like the paper's Table 2 and write a Figure-4-style plot, the
MCAP recordings and (with --json) every number, into a run folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from retrace.demo.pipeline import DemoOptions
from retrace.runtime.process import exit_on_sigterm
from retrace.sim.terrain import DEMO_TERRAINS


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace demo``."""
    parser = argparse.ArgumentParser(prog="retrace demo", description=__doc__)
    parser.add_argument("--terrain", choices=DEMO_TERRAINS, default="indoor",
                        help="indoor (carpet), wet-grass, or wet-grass-harsh (a stress test; default indoor)")
    parser.add_argument("--speed", type=float, default=0.35, help="commanded repeat speed, m/s (default 0.35)")
    parser.add_argument("--controller", choices=["smc", "baseline"], default="smc")
    parser.add_argument("--rate", type=float, default=2.0,
                        help="simulation speed as a multiple of real time (default 2; the simulated camera "
                             "keeps its 10 Hz of sim time up to about 4 on 2 cores)")
    parser.add_argument("--seed", type=int, default=1, help="seed of slip, noise and appearance (default 1)")
    parser.add_argument("--route", default="builtin", help="builtin (40 m), short (6 m), or a route plan TOML")
    parser.add_argument("--start-offset-m", type=float, default=0.0, help="lateral start offset of the repeat")
    parser.add_argument("--start-offset-deg", type=float, default=0.0, help="heading start offset of the repeat")
    parser.add_argument("--camera-rate-hz", type=float, default=10.0,
                        help="camera frames per second of sim time (default 10; K_p, K_θ act per frame)")
    parser.add_argument("--camera-latency-ms", type=float, default=0.0,
                        help="the simulated camera's capture-to-publish delay, ms (default 0)")
    parser.add_argument("--paper-planner", action="store_true",
                        help="repeat with Table 1's planner exactly (K_θ = 0.01, raw image offsets, no gate)")
    parser.add_argument("--run-dir", default=None, help="where to write (default runs/demo-<time>)")
    parser.add_argument("--json", default=None, metavar="PATH", help="write every figure of the table as JSON")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Teach, repeat, evaluate; exit 0 if the repeat succeeded."""
    args = build_parser().parse_args(argv)
    exit_on_sigterm()
    from retrace.demo.evaluation import evaluate_demo, write_json
    from retrace.demo.pipeline import repeat, teach
    from retrace.route.format import load_route

    run_dir = Path(args.run_dir or f"runs/demo-{time.strftime('%Y%m%d-%H%M%S')}")
    run_dir.mkdir(parents=True, exist_ok=True)
    opts = DemoOptions(terrain=args.terrain, speed_mps=args.speed, controller=args.controller, rate=args.rate,
                       seed=args.seed, route=args.route, run_dir=run_dir, start_offset_m=args.start_offset_m,
                       start_offset_deg=args.start_offset_deg, camera_rate_hz=args.camera_rate_hz,
                       camera_latency_ms=args.camera_latency_ms,
                       planner_args=("--paper",) if args.paper_planner else ())
    t0 = time.monotonic()

    def progress(line: str) -> None:
        print(f"[{time.monotonic() - t0:6.1f} s] {line}", file=sys.stderr, flush=True)

    route_dir = run_dir / "route"
    progress(f"run folder {run_dir}; teaching the {args.route} route on {args.terrain} at {args.rate}× real time")
    teach(opts, route_dir, progress)
    route = load_route(route_dir)
    progress(f"repeating with {args.controller} at {args.speed} m/s")
    _, finished = repeat(opts, route_dir, progress)
    if not finished:
        progress("the planner did not report the end of the route")
    label = f"{args.controller} {args.terrain} {args.speed} m/s"
    result = evaluate_demo(run_dir / "teach.mcap", run_dir / "repeat.mcap", run_dir / "figure4.png", label,
                           args.seed, [k.stamp_ns for k in route.keyframes])
    print(result.table)
    print(f"\nfigure: {result.figure}\nrecordings: {run_dir / 'teach.mcap'}, {run_dir / 'repeat.mcap'}")
    if args.json:
        write_json(Path(args.json), result, dataclasses.asdict(opts))
        print(f"json: {args.json}")
    progress("done")
    return 0 if result.report.succeeded else 1
