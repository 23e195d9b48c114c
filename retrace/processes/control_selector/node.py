"""The controller mux: forwards exactly one live controller's ``cmd_vel/<name>`` to ``cmd_vel``.

Selection is request/reply on ``@srv/control/select`` (``name=NAME``; ``none`` stops; no
parameter: read the active one and the live ones); a controller without a liveliness token, or
one alive but not publishing, is refused with the reason. One lock covers the active name and
forwarding, so a switch is atomic at the single consumer (docs/zenoh-mcap.md §7.3).

Safety chain (§7.4): when the active controller's token disappears (killed), the mux switches to
the first live, publishing ``--fallback``, or to none with an explicit zero on ``cmd_vel`` at
once. When its stream goes silent for ``--input-timeout-s`` (hung, or starved of CPU), the mux
fails over the same way if a fallback publishes; otherwise it sends the explicit zero and keeps
the controller selected but *stalled*, forwarding again only once it publishes afresh (as
twist_mux treats a timed-out input), so a hiccup stops the robot without ending the run. The
driver's own watchdog is the last line. ``control/active`` is published on every change and
once a second.

Freshness by stamp: a command stamped more than ``--max-command-age-s`` before the robot's clock
(or ``--max-command-ahead-s`` after it) is refused and counted, so a command held up on a link that
was down is never forwarded. Timeouts run on the process clock (sim time under ``--sim-time``:
a simulation held by lockstep is not "silent"). Each controller's stream has its own latest-only
queue, and the selector listens only to the streams of controllers it knows (named by
``--initial``/``--fallback``, or seen alive): a flood on any other ``cmd_vel/…`` key never reaches
it, and one on a known key cannot push another's commands out.
"""

from __future__ import annotations

import argparse
import threading
import time
from collections.abc import Callable

from retrace import messages
from retrace.bus import keys
from retrace.bus.keys import parse_liveliness
from retrace.bus.service_params import request_params
from retrace.core.freshness import stamp_problem
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain
from retrace.runtime.inputs import LATEST, Input
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec, ServiceSpec
from retrace.runtime.pace import PaceReporter
from retrace.runtime.process import add_process_arguments

#: A candidate that has not published for this long is "alive but silent" and not selectable.
SELECTABLE_SILENCE_S = 0.5
#: Controllers' streams the selector listens to (cmd_vel/<name>), at most.
MAX_CANDIDATES = 32


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the control selector."""
    parser = ArgumentParser(prog="retrace control-selector", description=plain(__doc__))
    parser.add_argument("--fallback", action="append", default=[], metavar="NAME",
                        help="standby controller to fail over to, in order of preference (repeatable)")
    parser.add_argument("--initial", default="", metavar="NAME",
                        help="select this controller as soon as it is alive and publishing")
    parser.add_argument("--input-timeout-s", type=float, default=0.1,
                        help="the active controller silent this long counts as lost (default 0.1 s)")
    parser.add_argument("--max-command-age-s", type=float, default=0.2,
                        help="refuse a command stamped longer than this before the robot's clock (default 0.2 s)")
    parser.add_argument("--max-command-ahead-s", type=float, default=0.05,
                        help="refuse a command stamped longer than this after the robot's clock (default 0.05 s)")
    add_process_arguments(parser, default_name="control_selector")
    return parser


SPEC = NodeSpec(
    name="control_selector", parser=build_parser, paced=True,
    about="forwards exactly one live controller's commands to cmd_vel, with failover",
    inputs=(InputSpec(keys.CMD_VEL + "/*", messages.VelocityCommand,
                      "the commands of each controller it knows (cmd_vel/<name>: --initial, --fallback, "
                      "or seen alive), latest only, one queue each", policy=LATEST),),
    outputs=(
        OutputSpec(keys.CMD_VEL, messages.VelocityCommand, "per forwarded command",
                   "the selected controller's commands, or an explicit zero", command=True),
        OutputSpec(keys.CONTROL_ACTIVE, messages.ActiveController, "on change, 1 Hz", "which controller drives"),
    ),
    services=(ServiceSpec("@srv/control/select", "select a controller (none stops), or read the selection",
                          "retrace control use|list"),),
)


class Selector:
    """Active controller, live controllers, last command times; the forwarding and switching rules."""

    def __init__(self, runtime: Node, fallback: list[str], input_timeout_s: float,
                 initial: str = "", max_age_s: float = 0.2, max_ahead_s: float = 0.05) -> None:
        self.runtime, self.log = runtime, runtime.log
        # seconds on the process clock: sim time under --sim-time, monotonic wall time otherwise
        self.clock_s: Callable[[], float] = ((lambda: runtime.now_ns() / 1e9) if runtime.sim_time
                                             else time.monotonic)
        self.max_age_ns, self.max_ahead_ns = round(max_age_s * 1e9), round(max_ahead_s * 1e9)
        self.fallback, self.timeout_s, self.initial = fallback, input_timeout_s, initial
        self.lock = threading.Lock()
        self.active: str | None = None
        self.alive: dict[str, set[str]] = {}
        self.last_rx: dict[str, float] = {}  # monotonic time of each candidate's last command
        self.last_cmd: dict[str, messages.VelocityCommand] = {}
        self.active_since = 0.0
        self.out = runtime.output(keys.CMD_VEL)
        self.active_pub = runtime.output(keys.CONTROL_ACTIVE)
        self.reason = "start"
        self.stalled = False  # the active controller timed out: zero sent, waiting for it to resume
        self.closing = False  # set before the session closes: callbacks then publish nothing

    # ------------------------------------------------------------------ bus callbacks
    def on_command(self, message: messages.VelocityCommand, key: str) -> None:
        name = key.rsplit("/", 1)[-1]
        now_ns = self.runtime.now_ns()
        if self.runtime.sim_time and now_ns == 0:  # no sim clock yet: nothing to judge it by
            self.runtime.counters.add("commands_before_clock")
            return
        problem = stamp_problem(message.stamp_ns, now_ns, self.max_age_ns, self.max_ahead_ns)
        if problem is not None:
            counter, why = problem
            self.runtime.counters.add(f"{counter}_commands_refused")
            self.runtime.limited_log.warning(counter, "refused a command from %s: %s", name, why)
            return
        with self.lock:
            self.last_rx[name] = self.clock_s()
            self.last_cmd[name] = message
            if name == self.active:
                if self.stalled:
                    self.stalled = False
                    self.log.info("active controller %s publishes again: forwarding", name)
                    self.runtime.counters.add("resumed")
                self._forward(name, message)

    def _forward(self, name: str, message: messages.VelocityCommand) -> None:
        if self.closing:
            return
        self.out.put(messages.VelocityCommand(self.out.next_seq(), message.stamp_ns, message.frame_id,
                                              message.vx_mps, message.omega_radps, name))
        self.runtime.counters.add("forwarded")

    def on_liveliness(self, key: str, alive: bool) -> None:
        parsed = parse_liveliness(key)
        if parsed is None:
            return
        _, _, name, instance = parsed
        with self.lock:
            instances = self.alive.setdefault(name, set())
            (instances.add if alive else instances.discard)(instance)
            if not instances and name == self.active:
                self._switch(self._fallback_for(name), f"{name} lost (liveliness)")

    def on_select(self, params: dict[str, str], payload: bytes | None) -> messages.ServiceReply:
        """``name=NAME`` selects (``none`` stops); without it, reports the active and live ones."""
        try:
            want = request_params(params, payload).get("name")
        except ValueError as exc:
            return messages.ServiceReply(0, time.time_ns(), "", False, str(exc))
        with self.lock:
            live = self._live()
            values = {"alive": ",".join(live)}
            if want is None:
                values["active"] = self.active or ""
                return messages.ServiceReply(0, time.time_ns(), "", True, "current selection", values)
            problem = self._selectable_problem(want)
            if problem is None:
                self._switch(None if want == "none" else want, "request")
            values["active"] = self.active or ""
        if problem is not None:
            self.runtime.counters.add("select_refused")
            self.log.warning("select %r refused: %s", want, problem)
            return messages.ServiceReply(0, time.time_ns(), "", False, problem, values)
        return messages.ServiceReply(0, time.time_ns(), "", True, f"active: {want}", values)

    def known(self) -> list[str]:
        """Every controller name seen alive so far."""
        with self.lock:
            return sorted(self.alive)

    # ------------------------------------------------------------------ rules (caller holds the lock)
    def _live(self) -> list[str]:
        return sorted(name for name, ids in self.alive.items() if ids)

    def _fresh(self, name: str, within_s: float) -> bool:
        return self.clock_s() - self.last_rx.get(name, -1e9) <= within_s

    def _selectable_problem(self, name: str) -> str | None:
        if name == "none":
            return None
        try:
            keys.check_chunk(name)
        except ValueError as exc:
            return str(exc)
        if name not in self._live():
            return f"controller {name!r} is not alive (alive: {', '.join(self._live()) or 'none'})"
        if not self._fresh(name, SELECTABLE_SILENCE_S):
            return f"controller {name!r} is alive but has not published for {SELECTABLE_SILENCE_S} s"
        return None

    def _fallback_for(self, lost: str) -> str | None:
        for name in self.fallback:
            if name != lost and name in self._live() and self._fresh(name, self.timeout_s):
                return name
        return None

    def _switch(self, name: str | None, reason: str) -> None:
        previous, self.active, self.reason = self.active, name, reason
        self.stalled = False
        self.active_since = self.clock_s()
        if name is None:  # explicit zero first; the driver's watchdog is the last line
            self._send_zero()
        elif name != previous and self._fresh(name, self.timeout_s) and name in self.last_cmd:
            # the switch shows at cmd_vel at once: the new one's latest command, computed while it
            # tracked the applied command (bumpless), instead of waiting for its next tick
            self._forward(name, self.last_cmd[name])
        self.log.info("active controller: %s (%s; was %s)", name or "none", reason, previous or "none")
        self.runtime.counters.add("switches")
        self.runtime.info["active"] = name or ""
        self._publish_active()

    def _send_zero(self) -> None:
        if self.closing:
            return
        self.out.put(messages.VelocityCommand(self.out.next_seq(), self.runtime.now_ns(), "base_link",
                                              0.0, 0.0, "control_selector"))
        self.runtime.counters.add("explicit_zero")

    def _publish_active(self) -> None:
        if self.closing:
            return
        self.active_pub.put(messages.ActiveController(self.active_pub.next_seq(), self.runtime.now_ns(), "",
                                                      self.active or "", self.reason))

    # ------------------------------------------------------------------ periodic checks
    def check(self) -> None:
        """Input timeout of the active stream; initial selection; nothing else."""
        with self.lock:
            if self.active is not None:
                since = max(self.last_rx.get(self.active, -1e9), self.active_since)
                silent_s = self.clock_s() - since
                if silent_s > self.timeout_s and not self.stalled:
                    lost = self.active
                    fallback = self._fallback_for(lost)
                    if fallback is not None:
                        self._switch(fallback, f"{lost} silent for {silent_s * 1e3:.0f} ms")
                    else:
                        self.stalled = True
                        self._send_zero()
                        self.runtime.counters.add("stalls")
                        self.log.warning("active controller %s silent for %.0f ms: explicit zero, waiting for it",
                                         lost, silent_s * 1e3)
            elif self.initial and self._selectable_problem(self.initial) is None:
                self._switch(self.initial, "initial")
                self.initial = ""

    def heartbeat(self) -> None:
        """``control/active`` for late joiners."""
        with self.lock:
            self._publish_active()


def main(argv: list[str] | None = None) -> int:
    """Run the mux until SIGINT/SIGTERM."""
    args = build_parser().parse_args(argv)
    if not 0 < args.input_timeout_s <= 5:
        build_parser().error("--input-timeout-s must be in (0, 5]")
    if not (args.max_command_age_s > 0 and args.max_command_ahead_s >= 0):
        build_parser().error("--max-command-age-s must be > 0 and --max-command-ahead-s ≥ 0")
    node = Node(SPEC, args)
    selector: Selector | None = None
    try:
        for name in [*args.fallback, *([args.initial] if args.initial else [])]:
            keys.check_chunk(name)
        selector = Selector(node, args.fallback, args.input_timeout_s, args.initial, args.max_command_age_s,
                            args.max_command_ahead_s)
        streams: dict[str, Input[messages.VelocityCommand]] = {}
        names_seen = -1  # selector.alive only grows: its size tells when a controller is new

        def listen_to_known() -> None:  # one latest-only queue per controller, declared on this thread
            nonlocal names_seen
            if len(selector.alive) == names_seen:
                return
            names_seen = len(selector.alive)
            for name in [*args.fallback, *([args.initial] if args.initial else []), *selector.known()]:
                if name not in streams and len(streams) < MAX_CANDIDATES:
                    streams[name] = node.queue_of(keys.CMD_VEL + "/*", keys.controller_cmd_vel(name),
                                                  f"cmd_vel_{name}")

        listen_to_known()
        node.bus.watch_liveliness(node.keys.liveliness_pattern("controller", "*"), selector.on_liveliness)
        node.bus.serve(node.keys.singleton_service("control", "select"), selector.on_select)
        node.info["fallback"] = ",".join(args.fallback)
        PaceReporter(node)  # a lockstep simulator waits for it to be up before sim time starts
        node.state = "running"
        next_heartbeat = time.monotonic()

        def check() -> None:
            nonlocal next_heartbeat
            listen_to_known()
            for stream in streams.values():
                for message, key in stream.take_all_with_keys():
                    selector.on_command(message, key)
            selector.check()
            if time.monotonic() >= next_heartbeat:
                selector.heartbeat()
                next_heartbeat += 1.0

        node.run(tick=check, wait_s=0.005)  # commands at once; the input timeout checked at least every 5 ms
    finally:
        if selector is not None:
            with selector.lock:
                selector.closing = True
        node.close()
    return 0
