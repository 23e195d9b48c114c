"""``retrace teach-drive``: stand-in for the person driving a teach run in simulation.

Follows a planned route (built-in, short, or a TOML plan) on ``sim/ground_truth``: a ``cmd_vel``
for each ground-truth message (50 Hz of sim time; run with ``--sim-time``), stamped with its
stamp, like `retrace teleop` would drive; stops and exits 0 at the end of the plan. Exits 1 if
ground truth stops arriving for a second of the process clock.
"""

from __future__ import annotations

import argparse
import dataclasses

from retrace import messages
from retrace.bus import keys
from retrace.jackal.kinematics import MAX_SPEED_MPS
from retrace.runtime.arguments import ArgumentParser, float_up_to
from retrace.runtime.help_text import plain
from retrace.runtime.inputs import fifo
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec
from retrace.runtime.pace import PaceReporter
from retrace.runtime.process import add_process_arguments
from retrace.sim.route_plan import expand, plan_from_name
from retrace.sim.scripted_drive import FollowerState, TeachDriveParams, teach_command

RATE_HZ = 50.0
GROUND_TRUTH_TIMEOUT_S = 1.0


def route_plan(text: str) -> str:
    """``type=`` of --route: builtin, short, or a route plan file that reads as a valid plan."""
    try:
        plan_from_name(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def build_parser() -> argparse.ArgumentParser:
    """Options of the scripted teach driver."""
    parser = ArgumentParser(prog="retrace teach-drive", description=plain(__doc__))
    parser.add_argument("--route", default="builtin", type=route_plan,
                        help="builtin, short, or a route plan TOML file")
    parser.add_argument("--speed-mps", type=float_up_to(MAX_SPEED_MPS, "m/s"), default=TeachDriveParams.speed_mps,
                        help="driving speed")
    add_process_arguments(parser, default_name="teach_drive")
    return parser


SPEC = NodeSpec(
    name="teach_drive", parser=build_parser, paced=True,
    about="drives a planned route on the simulator's ground truth, as a person would for a teach",
    inputs=(InputSpec(keys.SIM_GROUND_TRUTH, messages.GroundTruth, "where the robot really is",
                      policy=fifo(50)),),
    outputs=(OutputSpec(keys.CMD_VEL, messages.VelocityCommand, "one per ground truth (50 Hz)",
                        "the drive, stamped with the ground truth it answers", command=True),),
)


def main(argv: list[str] | None = None) -> int:
    """Drive until the plan is done (exit 0) or ground truth is lost (exit 1)."""
    args = build_parser().parse_args(argv)
    node = Node(SPEC, args)
    path = expand(plan_from_name(args.route))
    params = dataclasses.replace(TeachDriveParams(), speed_mps=args.speed_mps)
    cmd = node.output(keys.CMD_VEL)
    follower = FollowerState()
    code, stop_ticks = 0, 0
    last_truth_ns: int | None = None

    def on_truth(truth: messages.GroundTruth) -> None:
        nonlocal follower, stop_ticks, last_truth_ns
        if last_truth_ns is not None and truth.stamp_ns <= last_truth_ns:
            return
        last_truth_ns = truth.stamp_ns
        vx, omega, follower = teach_command(path, follower, truth.x_m, truth.y_m, truth.yaw_rad, params)
        node.state = "finished" if follower.done else "driving"
        node.info["plan_index"] = f"{follower.index}/{len(path.x_m) - 1}"
        cmd.put(messages.VelocityCommand(cmd.next_seq(), truth.stamp_ns, "base_link", vx, omega, node.name))
        if follower.done:
            stop_ticks += 1

    def check() -> None:
        nonlocal code
        now_ns = node.now_ns()
        if last_truth_ns is not None and (now_ns - last_truth_ns) / 1e9 > GROUND_TRUTH_TIMEOUT_S:
            node.log.error("ground truth is %.1f s old: stopping", (now_ns - last_truth_ns) / 1e9)
            code = 1
            node.stop()
        elif stop_ticks >= RATE_HZ // 2:  # half a second of zeros, then leave
            node.stop()

    node.on(keys.SIM_GROUND_TRUTH, on_truth)
    PaceReporter(node)  # a lockstep simulator waits for it to be up before sim time starts
    node.state = "waiting for ground truth"
    try:
        node.run(tick=check, wait_s=0.1)
    finally:
        node.close()
    return code
