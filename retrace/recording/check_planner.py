"""The planner ``retrace replay --check`` replays into: one already running in the namespace,
or one started from what the recording says the live planner ran with (``planner/setup``)."""

from __future__ import annotations

import argparse
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from retrace import messages
from retrace.bus import keys
from retrace.route.format import RouteError, load_route
from retrace.runtime.process import ProcessRuntime

#: How long a started planner may take to come up (loading a long route on a busy machine).
START_TIMEOUT_S = 60.0


class CheckError(Exception):
    """Why --check cannot run: no planner, the route is missing or not the recorded one."""


class CheckedPlanner:
    """Finds or starts the planner for a --check; ``close`` stops the one it started."""

    def __init__(self, runtime: ProcessRuntime, args: argparse.Namespace,
                 setup: messages.PlannerSetup | None) -> None:
        self.runtime, self.args, self.setup = runtime, args, setup
        self.proc: subprocess.Popen[bytes] | None = None
        self.folder: Path | None = None
        self.description = ""
        self.announced: list[messages.PlannerSetup] = []  # what the planner says it runs with
        runtime.bus.subscribe(keys.PLANNER_SETUP, messages.PlannerSetup, self.announced.append)

    def _wait_announced(self, timeout_s: float) -> messages.PlannerSetup | None:
        """The planner's own planner/setup: sent once its inputs are subscribed."""
        end = time.monotonic() + timeout_s
        while not self.announced:
            if time.monotonic() > end or self.runtime.stop_event.is_set():
                return None
            if self.proc is not None and self.proc.poll() is not None:
                raise CheckError(f"the planner exited at start: {self.log_tail()}")
            time.sleep(0.05)
        return self.announced[-1]

    def _running(self) -> list[str]:
        return self.runtime.bus.alive(self.runtime.keys.liveliness_pattern("planner"), timeout_s=1.0)

    def start(self) -> None:
        """Use the running planner, or start the recorded one; CheckError says why not."""
        mode = self.args.planner
        if mode in ("auto", "running"):
            running = self._running()
            if running:
                self.description = f"the running planner {running[0].rsplit('/', 2)[-2]}"
                announced = self._wait_announced(3.0)
                if announced is not None and self.setup is not None and (
                        announced.route_sha256 != self.setup.route_sha256
                        or announced.settings_toml != self.setup.settings_toml):
                    self.description += " (NOT the recorded route or settings: differences are expected)"
                return
            if mode == "running":
                raise CheckError("no planner is running in this namespace (--planner running)")
        if self.setup is None:
            raise CheckError("the recording does not say which planner made it (no planner/setup message): "
                             "start `retrace repeat ROUTE --sim-time` yourself and use --planner running")
        route_dir = Path(self.args.route or self.setup.route)
        try:
            route = load_route(route_dir)
        except RouteError as exc:
            raise CheckError(f"the recorded route: {exc} (give the folder with --route DIR)") from None
        if route.digest != self.setup.route_sha256:
            raise CheckError(f"{route_dir} is not the route the recording was made with (its digest "
                             f"{route.digest[:12]}… is not the recorded {self.setup.route_sha256[:12]}…)")
        self.folder = Path(tempfile.mkdtemp(prefix="retrace-check-"))
        settings = self.folder / "planner.toml"
        settings.write_text(self.setup.settings_toml)
        command = [sys.executable, "-m", "retrace", "repeat", str(route_dir), "--config", str(settings),
                   "--sim-time", "--robot", self.runtime.keys.robot, "--name", "replayed", "--batched"]
        command += ["--loop"] if self.setup.loop else []
        for endpoint in self.args.connect:
            command += ["--connect", endpoint]
        if self.args.zenoh_config:
            command += ["--zenoh-config", self.args.zenoh_config]
        log = (self.folder / "planner.log").open("wb")
        self.proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
        log.close()
        if self._wait_announced(START_TIMEOUT_S) is None:
            raise CheckError(f"the planner did not come up within {START_TIMEOUT_S:.0f} s")
        self.description = f"a planner started on {route_dir} with the recorded settings"

    def log_tail(self, lines: int = 5) -> str:
        """The end of the started planner's log."""
        if self.folder is None or not (self.folder / "planner.log").exists():
            return ""
        return " | ".join((self.folder / "planner.log").read_text(errors="replace").splitlines()[-lines:])

    def close(self) -> None:
        """Stop the planner it started (SIGTERM, then SIGKILL) and remove its folder."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)
