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

from retrace.camera.latency import MAX_LATENCY_MS
from retrace.demo.pipeline import DemoError, DemoOptions
from retrace.jackal.kinematics import MAX_SPEED_MPS
from retrace.processes.teach_drive.node import route_plan
from retrace.runtime import interrupts
from retrace.runtime.arguments import (
    ArgumentParser,
    finite_float,
    float_in,
    float_up_to,
    non_negative_float,
    output_folder,
    output_path,
    positive_float,
)
from retrace.runtime.help_text import plain
from retrace.sim.terrain import DEMO_TERRAINS


def run_folder(text: str) -> Path:
    """``type=`` of --run-dir: a new or empty folder (a run never overwrites another)."""
    path = output_folder(text)
    if path.is_dir() and any(path.iterdir()):
        raise argparse.ArgumentTypeError(f"{text} already holds files (give a new or empty folder)")
    return path


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace demo``."""
    parser = ArgumentParser(prog="retrace demo", description=plain(__doc__))
    parser.add_argument("--terrain", choices=DEMO_TERRAINS, default="indoor",
                        help="indoor (carpet), wet-grass, or wet-grass-harsh (a stress test; default indoor)")
    parser.add_argument("--speed", type=float_up_to(MAX_SPEED_MPS, "m/s"), default=0.35,
                        help=f"commanded repeat speed, m/s, up to the Jackal's {MAX_SPEED_MPS:g} (default 0.35)")
    parser.add_argument("--controller", choices=["smc", "baseline"], default="smc")
    parser.add_argument("--rate", type=non_negative_float, default=0.0,
                        help="the fastest the simulation may run, as a multiple of real time (default 0: as "
                             "fast as the pipeline keeps up; it never runs ahead of it, so the result does "
                             "not depend on the rate or the machine's load)")
    parser.add_argument("--seed", type=int, default=1, help="seed of slip, noise and appearance (default 1)")
    parser.add_argument("--route", default="builtin", type=route_plan,
                        help="builtin (40 m), short (6 m), or a route plan TOML")
    parser.add_argument("--start-offset-m", type=finite_float, default=0.0, help="lateral start offset of the repeat")
    parser.add_argument("--start-offset-deg", type=finite_float, default=0.0, help="heading start offset of the repeat")
    parser.add_argument("--camera-rate-hz", type=positive_float, default=10.0,
                        help="camera frames per second of sim time (default 10; K_p, K_θ act per frame)")
    parser.add_argument("--camera-latency-ms", type=float_in(0.0, MAX_LATENCY_MS, "ms"), default=0.0,
                        help="the simulated camera's capture-to-publish delay, ms (default 0)")
    parser.add_argument("--paper-planner", action="store_true",
                        help="repeat with Table 1's planner exactly (K_θ = 0.01, raw image offsets, no gate)")
    parser.add_argument("--link", choices=["rosserial", "ros2"], default="rosserial",
                        help="rosserial: the Jackal driver on the simulated MCU (default); ros2: the simulator "
                             "as a ROS 2 Jazzy Jackal over rmw_zenoh, driven through retrace ros2-bridge")
    parser.add_argument("--run-dir", default=None, type=run_folder, help="where to write (default runs/demo-<time>)")
    parser.add_argument("--json", default=None, metavar="PATH", type=output_path,
                        help="write every figure of the table as JSON")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Teach, repeat, evaluate; exit 0 if the repeat succeeded, 1 if it failed or could not run."""
    args = build_parser().parse_args(argv)
    interrupts.install()
    from retrace.demo.evaluation import evaluate_demo, write_json
    from retrace.demo.health import format_health
    from retrace.demo.pipeline import repeat, teach
    from retrace.route.format import RouteError, load_route

    run_dir = Path(args.run_dir or f"runs/demo-{time.strftime('%Y%m%d-%H%M%S')}")
    run_dir.mkdir(parents=True, exist_ok=True)
    opts = DemoOptions(terrain=args.terrain, speed_mps=args.speed, controller=args.controller, rate=args.rate,
                       seed=args.seed, route=args.route, run_dir=run_dir, start_offset_m=args.start_offset_m,
                       start_offset_deg=args.start_offset_deg, camera_rate_hz=args.camera_rate_hz,
                       camera_latency_ms=args.camera_latency_ms, link=args.link,
                       planner_args=("--paper",) if args.paper_planner else ())
    t0 = time.monotonic()

    def progress(line: str) -> None:
        print(f"[{time.monotonic() - t0:6.1f} s] {line}", file=sys.stderr, flush=True)

    route_dir = run_dir / "route"
    pace = "as fast as the pipeline keeps up" if args.rate == 0 else f"at most {args.rate}× real time"
    progress(f"run folder {run_dir}; teaching the {args.route} route on {args.terrain}, {pace}")
    progress(f"to watch it from another terminal: env $(cat {run_dir}/bus.env) retrace view (or topic hz KEY, status)")
    try:
        taught = teach(opts, route_dir, progress)
        route = load_route(route_dir)
        progress(f"repeating with {args.controller} at {args.speed} m/s")
        repeated = repeat(opts, route_dir, progress)
    except (DemoError, RouteError) as exc:
        log = f" (log: {exc.log})" if getattr(exc, "log", None) else ""
        print(f"retrace demo: {exc}{log}", file=sys.stderr)
        return 1
    if not repeated.finished:
        progress("the planner did not report the end of the route")
    label = f"{args.controller} {args.terrain} {args.speed} m/s"
    try:
        result = evaluate_demo(run_dir / "teach.mcap", run_dir / "repeat.mcap", run_dir / "figure4.png", label,
                               args.seed, [k.stamp_ns for k in route.keyframes])
    except (ValueError, OSError) as exc:  # a recording without what the evaluation needs
        print(f"retrace demo: cannot evaluate the run: {exc} (recordings in {run_dir})", file=sys.stderr)
        return 1
    print(result.table)
    print()
    print(format_health("teach", taught.health))
    print(format_health("repeat", repeated.health))
    if repeated.health.problems and result.report.succeeded:
        print("note: the repeat meets the metrics, but its health is flagged above")
    print(f"\nfigure: {result.figure}\nrecordings: {run_dir / 'teach.mcap'}, {run_dir / 'repeat.mcap'}")
    if args.json:
        write_json(Path(args.json), result, dataclasses.asdict(opts),
                   {"teach": taught.health.to_dict(), "repeat": repeated.health.to_dict()})
        print(f"json: {args.json}")
    progress("done")
    return 0 if result.report.succeeded else 1
