"""What every retrace process shares: command-line options for the bus, logging, a liveliness
token per instance, a status service with message counters, and clean shutdown on signals.

A process's ``main`` builds its parser with :func:`add_process_arguments`, makes a
:class:`ProcessRuntime`, wires its core to the bus, then blocks in :meth:`ProcessRuntime.wait`.
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import signal
import socket
import threading
import time
from collections.abc import Callable
from types import FrameType

import zenoh

from retrace import messages
from retrace.bus import keys as keymod
from retrace.bus.config import BusConfig
from retrace.bus.log_limit import RateLimitedLog
from retrace.bus.session import Bus
from retrace.runtime.arguments import namespace
from retrace.runtime.clock import BusClock, Clock, WallClock
from retrace.runtime.log_stream import BusLogHandler

DEFAULT_ROBOT = "jackal"
_RUST_SOURCE = re.compile(r" at /\S+\.rs:\d+\.?")
#: After SIGINT/SIGTERM a process that has not ended within this long is ended at once (a
#: recorder draining a full queue takes a few seconds); after a second signal, within HURRIED_EXIT_S.
ORDERLY_EXIT_S = 30.0
HURRIED_EXIT_S = 3.0


def add_process_arguments(parser: argparse.ArgumentParser, default_name: str | None = None) -> None:
    """Options every process takes: namespace, instance name, Zenoh endpoints, clock, logging."""
    group = parser.add_argument_group("bus and runtime")
    group.add_argument("--robot", default=os.environ.get("RETRACE_ROBOT", DEFAULT_ROBOT), type=namespace,
                       help="robot namespace: keys live under retrace/<robot>/ (env RETRACE_ROBOT)")
    group.add_argument("--name", default=default_name, type=namespace,
                       help="instance name shown by `retrace status` (default: the process kind)")
    group.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                       help="Zenoh endpoint to connect to, e.g. tcp/192.168.1.10:7447 (repeatable)")
    group.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                       help="Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)")
    group.add_argument("--zenoh-config", default=None, metavar="FILE",
                       help="Zenoh JSON5 config file (TLS, auth, routers); options above override it")
    group.add_argument("--zenoh-mode", default="peer", choices=["peer", "client", "router"],
                       help="Zenoh session mode (default: peer)")
    group.add_argument("--sim-time", action="store_true",
                       default=os.environ.get("RETRACE_SIM_TIME") == "1",
                       help="take time from sim/clock (simulation and replay) instead of the wall clock")
    group.add_argument("--batched", action="store_true",
                       help="publish in batches, not each message at once: more throughput, more latency "
                            "(for a process fed as fast as it can go, as replay --check feeds its planner)")
    group.add_argument("--log-level", default=os.environ.get("RETRACE_LOG_LEVEL", "INFO"),
                       help="DEBUG, INFO, WARNING or ERROR")


def bus_config_from_args(args: argparse.Namespace) -> BusConfig:
    """The BusConfig described by the common options, on top of the RETRACE_* environment."""
    return BusConfig.from_env().with_overrides(
        connect=tuple(args.connect), listen=tuple(args.listen),
        config_file=args.zenoh_config, mode=args.zenoh_mode if args.zenoh_mode != "peer" else None,
        batched=bool(getattr(args, "batched", False)) or None,
    )


def open_bus(robot: str, config: BusConfig, who: str, lossless: bool = False) -> Bus:
    """A Bus, or exit with one line naming why the session could not open (a config file that
    is missing or malformed, an endpoint that is wrong or taken)."""
    try:
        return Bus(robot, config, lossless=lossless)
    except (OSError, zenoh.ZError) as exc:
        text = _RUST_SOURCE.sub("", str(exc)).strip()  # Zenoh appends where in its sources it failed
        reason = text.splitlines()[0] if text else type(exc).__name__
        raise SystemExit(f"{who}: cannot join the Zenoh network: {reason}") from None


def setup_logging(level: str, name: str) -> None:
    """One log line format for every process: time, process name, level, message."""
    logging.basicConfig(
        level=getattr(logging, level.upper(), logging.INFO),
        format=f"%(asctime)s {name} %(levelname)s %(name)s: %(message)s",
    )


class ProcessRuntime:
    """Bus, identity, counters, status service and shutdown of one process instance."""

    def __init__(self, kind: str, args: argparse.Namespace) -> None:
        self.kind = keymod.check_chunk(kind)
        self.name = keymod.check_chunk(args.name or kind)
        setup_logging(args.log_level, f"{self.kind}/{self.name}")
        self.log = logging.getLogger(f"retrace.{self.kind}")
        #: Lines that may repeat every tick or every message: at most one a second per reason.
        self.limited_log = RateLimitedLog(self.log)
        self.stop_event = threading.Event()
        #: Set by a second SIGINT/SIGTERM: whatever this process is still stopping, kill it now.
        self.hurry = threading.Event()
        self.signals_received = 0
        self.closed = False
        self.state = "starting"
        self.info: dict[str, str] = {}
        self.started_ns = time.time_ns()
        self.bus = open_bus(args.robot, bus_config_from_args(args), f"retrace {kind}",
                            lossless=bool(args.sim_time))
        self.keys = self.bus.keys
        self.counters = self.bus.counters
        self.sim_time = bool(args.sim_time)
        self.clock: Clock = BusClock(self.bus) if self.sim_time else WallClock()
        self._close_hooks: list[Callable[[], None]] = []
        self._log_handler = BusLogHandler(self.bus, self.kind, self.name, self.clock.now_ns)
        logging.getLogger().addHandler(self._log_handler)  # log lines also on the bus (``@log/...``)
        self.bus.serve(
            self.keys.service(self.kind, self.name, self.bus.instance, "status"), self._on_status
        )
        self.bus.declare_token(self.keys.liveliness(self.kind, self.name, self.bus.instance))
        self._install_signal_handlers()
        self.log.info("up as %s/%s instance %s in namespace %s (pid %d)",
                      self.kind, self.name, self.bus.instance, self.keys.robot, os.getpid())

    def _install_signal_handlers(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return

        def stop(signum: int) -> None:
            if self.signals_received > 1:
                self.log.info("%s received again: stopping now", signal.Signals(signum).name)
                self.hurry.set()
                deadline_s = HURRIED_EXIT_S
            else:
                self.log.info("%s received: stopping", signal.Signals(signum).name)
                deadline_s = ORDERLY_EXIT_S
            self.stop_event.set()
            # A process asked to stop always ends, even if its stopping hangs (a Zenoh session
            # that does not close keeps the interpreter waiting for its threads for ever).
            time.sleep(deadline_s)
            if self.closed and threading.main_thread().is_alive():
                return  # stopped, and the caller carries on (a test running the runtime in-process)
            # straight to stderr: a logging handler's lock may be held by the hung thread
            os.write(2, f"{self.kind}/{self.name}: still running {deadline_s:.0f} s after "
                        f"{signal.Signals(signum).name}: exiting now\n".encode())
            os._exit(128 + signum)

        def on_signal(signum: int, _frame: FrameType | None) -> None:
            # The handler runs on the main thread between two bytecodes, possibly inside
            # stop_event.wait() with the event's lock (not reentrant) held: Event.set() here
            # would wait for that lock for ever (a simulator hung on SIGTERM that way). A thread
            # takes the lock once the main thread has let go of it.
            self.signals_received += 1
            threading.Thread(target=stop, args=(signum,), name="signal-stop", daemon=True).start()

        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)

    def _on_status(self, _params: dict[str, str], _payload: bytes | None) -> messages.ProcessStatus:
        return messages.ProcessStatus(
            seq=0, stamp_ns=time.time_ns(), frame_id="", kind=self.kind, name=self.name,
            instance=self.bus.instance, pid=os.getpid(), host=socket.gethostname(),
            started_ns=self.started_ns, state=self.state, counters=self.counters.snapshot(),
            info={**self.info, **{k: " ".join(sorted(v)) for k, v in self.bus.declared.items()}},
        )

    def now_ns(self) -> int:
        """The process's current time (wall or sim clock) in ns."""
        return self.clock.now_ns()

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until asked to stop (or the timeout); True if stopping."""
        return self.stop_event.wait(timeout_s)

    def stop(self) -> None:
        """Ask every loop of this process to end."""
        self.stop_event.set()

    def on_close(self, hook: Callable[[], None]) -> None:
        """Run ``hook`` (last registered first) just before the session closes."""
        self._close_hooks.append(hook)

    def close(self) -> None:
        """Run the close hooks, withdraw the liveliness token and close the session."""
        self.state = "stopped"
        self.stop_event.set()
        for hook in reversed(self._close_hooks):
            try:
                hook()
            except Exception as exc:  # a hook must not keep the session open
                self.log.warning("on close: %s", exc)
        self._close_hooks.clear()
        self.log.info("stopped")
        logging.getLogger().removeHandler(self._log_handler)
        self.bus.close()
        self.closed = True

