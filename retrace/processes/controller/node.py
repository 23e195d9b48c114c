"""Runs one control law on ``odom`` and ``planner/reference`` and publishes ``cmd_vel/<name>``,
whether it is the active controller or a hot standby.

``--trigger reference`` (default): a command for each reference, computed with the odometry of the
reference's stamp (the planner answers each odometry message with one) and stamped with it, so a
command carries the robot's clock and is the same whatever the load; at least one every 2.5
periods of the process clock while references stop (zero once they are stale).
``--trigger clock``: a command every period of the process clock from the latest odometry and
the latest reference brought to the odometry's stamp (:func:`reference_at_odometry`).

Safety: a zero command (with a logged, counted reason) when odometry or the reference is missing,
older than ``--stale-s`` by its stamp against the clock, invalid, or asks to stop. Bumpless
transfer: while it is not the controller whose commands reach ``cmd_vel``, it restarts its law
from the command applied now (the selected ``cmd_vel``) every tick, so the first command the
selector forwards after a switch continues from the applied one within the acceleration limits.
Gains: ``@srv/controller/<name>/<instance>/gains`` (no parameters: read; ``key=value``: set).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import threading
import time
from collections.abc import Callable

from retrace import messages
from retrace.bus import keys
from retrace.bus.service_params import request_params
from retrace.core.control.errors import TrackingReference, TrackingState
from retrace.core.control.law import LAWS, make_law, parse_gains
from retrace.core.control.limits import DEFAULT_CATCH_UP_FRACTION, ZERO, Command, CommandLimits
from retrace.core.fields import by_name
from retrace.core.ssmr import JACKAL_LIMITS
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain
from retrace.runtime.inputs import fifo
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec, ServiceSpec
from retrace.runtime.pace import PaceReporter
from retrace.runtime.process import add_process_arguments

#: --trigger reference: with no reference for this many periods, a command from what there is.
FALLBACK_PERIODS = 2.5
#: Command limits that the gains service sets alongside the law's gains.
LIMIT_GAINS = ("max_speed_mps", "catch_up_fraction")


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the controller process."""
    parser = ArgumentParser(prog="retrace controller", description=plain(__doc__))
    parser.add_argument("--law", required=True, choices=sorted(LAWS), help="control law to run")
    parser.add_argument("--rate-hz", type=float, default=50.0, help="command rate (default 50 Hz)")
    parser.add_argument("--max-speed-mps", type=float, default=0.35,
                        help="commanded maximum speed (default 0.35 m/s, the paper's)")
    parser.add_argument("--catch-up-fraction", type=float, default=DEFAULT_CATCH_UP_FRACTION,
                        help="a tracking law may exceed the commanded maximum by this fraction to catch up "
                             f"with its reference (default {DEFAULT_CATCH_UP_FRACTION}; 0: a hard maximum)")
    parser.add_argument("--max-accel-mps2", type=float, default=JACKAL_LIMITS.max_accel_mps2,
                        help=f"command ramp limit (default the Jackal's {JACKAL_LIMITS.max_accel_mps2} m/s²)")
    parser.add_argument("--max-yaw-accel-radps2", type=float, default=JACKAL_LIMITS.max_yaw_accel_radps2,
                        help=f"command ramp limit (default the Jackal's {JACKAL_LIMITS.max_yaw_accel_radps2} rad/s²)")
    parser.add_argument("--stale-s", type=float, default=0.2,
                        help="odometry or reference older than this (by stamp) → zero (default 0.2 s)")
    parser.add_argument("--gain", action="append", default=[], metavar="KEY=VALUE",
                        help="set a gain (or limit) at start, as `retrace control set` would (repeatable)")
    parser.add_argument("--trigger", choices=["reference", "clock"], default="reference",
                        help="reference: a command for each planner reference, with the odometry of its stamp "
                             "(default); clock: a command every period of the process clock")
    add_process_arguments(parser)
    return parser


#: --trigger reference: odometry messages kept to pair with the references that answer them.
ODOM_KEPT = 100
#: This controller's own output stream, ``cmd_vel/<its name>``.
COMMANDS = keys.CMD_VEL + "/{name}"

SPEC = NodeSpec(
    name="controller", parser=build_parser, paced=True,
    about="runs one control law on odometry and the planner's reference, active or on hot standby",
    inputs=(
        InputSpec(keys.ODOM, messages.WheelOdometry, "the robot's state", policy=fifo(ODOM_KEPT)),
        InputSpec(keys.PLANNER_REFERENCE, messages.Reference, "what to track: a command for each",
                  policy=fifo(ODOM_KEPT)),
        InputSpec(keys.CMD_VEL, messages.VelocityCommand, "the command applied now (bumpless transfer)"),
        InputSpec(keys.CONTROL_ACTIVE, messages.ActiveController, "which controller drives"),
    ),
    outputs=(OutputSpec(COMMANDS, messages.VelocityCommand,
                        "one per reference (--trigger reference) or --rate-hz", "this law's commands, for the "
                        "selector; stamped with the odometry they answer", command=True),),
    services=(ServiceSpec("@srv/controller/{name}/<instance>/gains", "read or set the law's gains and limits",
                          "retrace control set|list"),),
)


def state_from(odom: messages.WheelOdometry) -> TrackingState:
    """The controller's view of the robot from an odometry message."""
    return by_name(TrackingState, odom)


def reference_from(ref: messages.Reference) -> TrackingReference:
    """The controller's view of the desired trajectory from a planner reference."""
    return by_name(TrackingReference, ref)


def reference_at_odometry(ref: messages.Reference, odom: messages.WheelOdometry) -> TrackingReference:
    """The reference brought to the odometry's stamp. The planner answers each odometry message with
    the reference for its stamp, one hop later, so a tick usually holds odometry one message newer
    than the reference: compared as they are, the robot would look ahead of its reference by
    v·20 ms (12 mm at 0.6 m/s), a lag it then chases."""
    return reference_from(ref).advanced((odom.stamp_ns - ref.stamp_ns) * 1e-9)


class Controller:
    """Latest inputs, the law, and one tick's decision; shared by the bus callbacks and the loop."""

    def __init__(self, runtime: Node, law_kind: str, limits: CommandLimits, stale_s: float,
                 period_s: float) -> None:
        self.runtime, self.name = runtime, runtime.name
        self.law = make_law(law_kind, limits)
        self.stale_ns, self.period_s = int(stale_s * 1e9), period_s
        self.lock = threading.Lock()
        self.odom: messages.WheelOdometry | None = None
        self.reference: messages.Reference | None = None
        self.applied = ZERO
        self.applied_source = ""
        self.active_name = ""

    # bus callbacks: store and return
    def on_odom(self, message: messages.WheelOdometry) -> None:
        with self.lock:
            self.odom = message

    def on_reference(self, message: messages.Reference) -> None:
        with self.lock:
            self.reference = message

    def on_applied(self, message: messages.VelocityCommand) -> None:
        with self.lock:
            self.applied = Command(message.vx_mps, message.omega_radps)
            self.applied_source = message.source

    def on_active(self, message: messages.ActiveController) -> None:
        with self.lock:
            self.active_name = message.name

    def on_gains(self, params: dict[str, str], payload: bytes | None) -> messages.ServiceReply:
        """Read (no parameters) or set gains; refused with the reason, nothing changed, if invalid."""
        try:
            params = request_params(params, payload)
            changes = dict(params)
            limit_changes = parse_gains({name: changes.pop(name) for name in LIMIT_GAINS if name in changes})
            values = parse_gains(changes)
            limits = self.law.limits.updated(limit_changes) if limit_changes else None
            with self.lock:
                if values:
                    self.law.set_gains(values)
                if limits is not None:
                    self.law.set_limits(limits)
                gains = {**self.law.gains(), **{name: getattr(self.law.limits, name) for name in LIMIT_GAINS}}
        except ValueError as exc:
            self.runtime.counters.add("gains_refused")
            self.runtime.log.warning("gains refused: %s", exc)
            return messages.ServiceReply(0, time.time_ns(), "", False, str(exc))
        if params:
            self.runtime.counters.add("gains_set")
            self.runtime.log.info("gains set: %s", params)
        return messages.ServiceReply(0, time.time_ns(), "", True, "set" if params else "current gains",
                                     {k: repr(v) for k, v in gains.items()})

    def _problem(self, now_ns: int) -> str | None:
        for label, message in (("odometry", self.odom), ("reference", self.reference)):
            if message is None:
                return f"no {label} yet"
            age_ns = now_ns - message.stamp_ns
            if abs(age_ns) > self.stale_ns:
                return f"{label} is {age_ns / 1e9:+.3f} s old (limit {self.stale_ns / 1e9:.3f} s)"
        return None

    def tick(self, now_ns: int, odom: messages.WheelOdometry | None = None,
             reference: messages.Reference | None = None) -> Command:
        """This tick's command: the law's on ``odom`` and ``reference`` (default: the latest), or
        zero with a logged reason."""
        with self.lock:
            if odom is not None and reference is not None:
                self.odom, self.reference = odom, reference
            active = self.applied_source == self.name or self.active_name == self.name
            if not active:
                self.law.reset(self.applied)  # hot standby: continue from what is applied now
            problem = self._problem(now_ns)
            if problem is None:
                assert self.odom is not None and self.reference is not None
                if self.odom.stamp_ns != self.reference.stamp_ns:
                    self.runtime.counters.add("reference_advanced")
                command = self.law.step(state_from(self.odom), reference_at_odometry(self.reference, self.odom),
                                        self.period_s)
                problem = self.law.last_problem or None
            else:
                self.law.reset(ZERO)
                command = ZERO
        self.runtime.info["active"] = str(active).lower()
        if problem is not None:
            self.runtime.counters.add("zero_commands")
            self._log_problem(problem, active)
        return command

    def _log_problem(self, problem: str, active: bool) -> None:
        kind = problem.split(" ")[0] + problem.split(" ")[1]  # one line a second per kind of reason
        limited = self.runtime.limited_log
        (limited.warning if active else limited.info)(kind, "commanding zero: %s", problem)


def _run_on_references(node: Node, controller: Controller, publish: Callable[[int, Command], None],
                       period_s: float) -> None:
    """A command for each reference with the odometry of its stamp, stamped with it; while no
    reference comes, one every FALLBACK_PERIODS periods of the process clock (zero once the inputs
    are stale), so that a selector sees the controller alive before the planner runs. (A lockstep
    simulator holds just before its first step's time while it waits for everyone, so these are
    stamped before any odometry and answer none.)"""
    odometry: collections.OrderedDict[int, messages.WheelOdometry] = collections.OrderedDict()
    waiting: collections.deque[messages.Reference] = collections.deque(maxlen=ODOM_KEPT)
    period_ns = round(period_s * 1e9)
    last_command_ns = node.now_ns()

    def on_odometry(odom: messages.WheelOdometry) -> None:
        odometry[odom.stamp_ns] = odom
        while len(odometry) > ODOM_KEPT:
            odometry.popitem(last=False)

    def answer() -> None:
        nonlocal last_command_ns
        newest_odom_ns = next(reversed(odometry), -1)
        while waiting:
            ref = waiting[0]
            odom = odometry.get(ref.stamp_ns)
            if odom is None:
                if newest_odom_ns < ref.stamp_ns:
                    break  # its odometry is still on the way: wait for it
                odom = odometry[newest_odom_ns]  # lost on the way: the newest, the reference brought to it
                node.counters.add("reference_unpaired")
            waiting.popleft()
            publish(ref.stamp_ns, controller.tick(node.now_ns(), odom, ref))
            last_command_ns = node.now_ns()
        now_ns = node.now_ns()
        if now_ns - last_command_ns >= FALLBACK_PERIODS * period_ns:  # no reference: judge what there is
            node.counters.add("fallback_commands")
            publish(now_ns, controller.tick(now_ns))
            last_command_ns = now_ns

    node.on(keys.ODOM, on_odometry)
    node.on(keys.PLANNER_REFERENCE, waiting.append)
    PaceReporter(node)  # subscribed: a lockstep simulator may start
    node.run(tick=answer, wait_s=period_s)


def main(argv: list[str] | None = None) -> int:
    """Run the law until SIGINT/SIGTERM."""
    args = build_parser().parse_args(argv)
    if not (0 < args.rate_hz <= 1000 and min(args.max_speed_mps, args.stale_s, args.max_accel_mps2,
                                             args.max_yaw_accel_radps2) > 0):
        build_parser().error("--rate-hz, --max-speed-mps, --max-*-accel and --stale-s must be positive")
    if not 0 <= args.catch_up_fraction <= 1:
        build_parser().error("--catch-up-fraction must be within [0, 1]")
    args.name = args.name or args.law
    runtime = Node(SPEC, args)
    try:
        period_s = 1.0 / args.rate_hz
        limits = dataclasses.replace(CommandLimits.for_robot(args.max_speed_mps,
                                                             catch_up_fraction=args.catch_up_fraction),
                                     max_accel_mps2=min(args.max_accel_mps2, JACKAL_LIMITS.max_accel_mps2),
                                     max_yaw_accel_radps2=min(args.max_yaw_accel_radps2,
                                                              JACKAL_LIMITS.max_yaw_accel_radps2))
        controller = Controller(runtime, args.law, limits, args.stale_s, period_s)
        initial = dict(item.partition("=")[::2] for item in args.gain)
        if initial:
            reply = controller.on_gains(initial, None)
            if not reply.ok:
                runtime.log.error("--gain refused: %s", reply.message)
                return 2
        runtime.info.update({"law": args.law, "rate_hz": str(args.rate_hz)})
        out = runtime.output(COMMANDS)

        def publish(stamp_ns: int, command: Command) -> None:
            out.put(messages.VelocityCommand(out.next_seq(), stamp_ns, "base_link", command.vx_mps,
                                             command.omega_radps, runtime.name))

        runtime.subscribe(keys.CMD_VEL, controller.on_applied)
        runtime.subscribe(keys.CONTROL_ACTIVE, controller.on_active)
        runtime.bus.serve(runtime.keys.service(runtime.kind, runtime.name, runtime.bus.instance, "gains"),
                          controller.on_gains)
        runtime.state = "running"
        if args.trigger == "clock":
            runtime.subscribe(keys.ODOM, controller.on_odom)
            runtime.subscribe(keys.PLANNER_REFERENCE, controller.on_reference)
            PaceReporter(runtime)  # a lockstep simulator waits for it to be up before sim time starts
            for now_ns in runtime.clock.ticks(period_s, runtime.stop_event):
                publish(now_ns, controller.tick(now_ns))
        else:
            _run_on_references(runtime, controller, publish, period_s)
    finally:
        runtime.close()
    return 0
