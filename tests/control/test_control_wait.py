"""`retrace control use NAME --wait SECONDS`: right after start-up the selector refuses a
controller that is not up yet; with --wait the tool asks again until it is, instead of failing."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from tests.conftest import ROOT, wait_for
from tests.control.rig import LoopRig
from tests.control.test_processes import CandidateWatch, _controller


def test_use_waits_for_a_controller_that_is_not_up_yet(processes, bus) -> None:
    rig = LoopRig(bus).start()
    try:
        selector = processes.start("control-selector")
        assert wait_for(lambda: "up as" in processes.log_of(selector), 30)
        once = subprocess.run([sys.executable, "-m", "retrace", "control", "use", "smc"], env={**os.environ},
                              cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert once.returncode == 1 and "not alive" in once.stdout, once.stdout + once.stderr
        tool = subprocess.Popen([sys.executable, "-m", "retrace", "control", "use", "smc", "--wait", "60"],
                                env={**os.environ}, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        try:
            time.sleep(1.5)
            assert tool.poll() is None, tool.communicate()[0]  # refused so far, still asking
            watch = CandidateWatch(bus)
            _controller(processes, "smc")
            assert wait_for(lambda: "smc" in watch.last, 30), "the controller did not start publishing"
            out, _ = tool.communicate(timeout=60)
            assert tool.returncode == 0 and "ok: active: smc" in out, out
        finally:
            if tool.poll() is None:
                tool.kill()
                tool.wait()
        t0 = time.monotonic()  # and a controller that never comes: refused once the wait is over
        ghost = subprocess.run([sys.executable, "-m", "retrace", "control", "use", "ghost", "--wait", "2"],
                               env={**os.environ}, cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert ghost.returncode == 1 and "not alive" in ghost.stdout, ghost.stdout + ghost.stderr
        assert 2.0 <= time.monotonic() - t0 < 30
    finally:
        rig.stop()
