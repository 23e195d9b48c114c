"""The control processes for real: selector + SMC + baseline as OS processes, a test-side robot
closing the loop over Zenoh. Switch latency at the ``cmd_vel`` key, bumpless switches, refusal
of dead controllers, SIGKILL of the active one → explicit zero, failover, gains at run time."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from retrace import messages
from retrace.bus import keys
from retrace.bus.service_params import pack_params
from tests.conftest import ROOT, wait_for
from tests.control.rig import LoopRig, max_steps

# Low ramp limits in these tests, so that a non-bumpless switch would show as a step.
ACCEL_MPS2, YAW_ACCEL_RADPS2 = 1.0, 2.0
STEP_V, STEP_W = ACCEL_MPS2 * 0.02, YAW_ACCEL_RADPS2 * 0.02
# The standby tracks the applied command as it sees it, which on a busy machine can be a tick or
# two behind the active one's latest: a switch may then ramp over up to three periods' worth
# (still far inside the Jackal's own limits, which the driver enforces). A switch that is not
# bumpless steps by 0.28 m/s and 1.4 rad/s here (measured with tracking disabled): 14× and 35×.
SLACK = 3.0
FAILOVER_SLACK = 5.0


class CandidateWatch:
    """Counts what each controller publishes on its own ``cmd_vel/<name>``."""

    def __init__(self, bus) -> None:
        self.lock = threading.Lock()
        self.last: dict[str, messages.VelocityCommand] = {}
        bus.subscribe(f"{keys.CMD_VEL}/*", messages.VelocityCommand, self._on, with_key=True)

    def _on(self, message: messages.VelocityCommand, key: str) -> None:
        with self.lock:
            self.last[key.rsplit("/", 1)[-1]] = message


def _select(bus, name: str) -> messages.ServiceReply:
    (reply,) = bus.request(bus.keys.singleton_service("control", "select"), messages.ServiceReply,
                           payload=pack_params({"name": name}), timeout_s=3.0)
    return reply


def _controller(processes, law: str, *extra: str):
    return processes.start("controller", "--law", law, "--max-accel-mps2", str(ACCEL_MPS2),
                           "--max-yaw-accel-radps2", str(YAW_ACCEL_RADPS2), *extra)


@pytest.fixture
def stack(processes, bus):
    """Selector (fallback baseline only where a test asks), SMC, baseline, and the robot rig."""
    watch = CandidateWatch(bus)
    rig = LoopRig(bus).start()
    procs = {"smc": _controller(processes, "smc"), "baseline": _controller(processes, "baseline")}
    yield processes, bus, rig, watch, procs
    rig.stop()


def _wait_ready(bus, watch, names) -> None:
    assert wait_for(lambda: all(n in watch.last for n in names), 30), "controllers did not start publishing"
    key = bus.keys.singleton_service("control", "select")

    def selector_sees_them() -> bool:
        replies = bus.request(key, messages.ServiceReply, timeout_s=1.0)
        return bool(replies) and all(n in replies[0].values["alive"].split(",") for n in names)

    assert wait_for(selector_sees_them, 30), "selector did not come up"


def _first_from(rig: LoopRig, source: str, since: float, timeout_s: float = 2.0) -> float | None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for t, m in rig.commands(since):
            if m.source == source:
                return t
        time.sleep(0.001)
    return None


def test_switch_while_driving_is_fast_and_bumpless(stack) -> None:
    processes, bus, rig, watch, _ = stack
    processes.start("control-selector", "--input-timeout-s", "0.5")  # a starved tick is not a stall here
    _wait_ready(bus, watch, ("smc", "baseline"))
    t = time.monotonic()
    assert wait_for(lambda: _select(bus, "smc").ok, 5)  # the selector may see the candidates a little later
    assert _first_from(rig, "smc", t) is not None
    time.sleep(1.5)  # drive under the SMC

    latencies = []
    for name in ("baseline", "smc", "baseline", "smc"):
        t = time.monotonic()
        reply = _select(bus, name)
        assert reply.ok, reply.message
        arrived = _first_from(rig, name, t)
        assert arrived is not None, f"no command from {name} after the switch"
        latencies.append(arrived - t)
        time.sleep(0.6)
    print(f"\nswitch latency at cmd_vel (request → first command of the new controller): "
          f"{[round(x * 1e3, 1) for x in latencies]} ms")
    # the < 50 ms target is measured by benchmarks/bench_controller.py; here, on a machine that
    # may be busy with other tests, the median must meet it and no switch may take a stop's time
    assert sorted(latencies)[len(latencies) // 2] < 0.05
    assert max(latencies) < 0.25

    moving = [m for _, m in rig.commands() if m.source in ("smc", "baseline")]
    sources = [m.source for m in moving]
    assert sum(a != b for a, b in itertools.pairwise(sources)) >= 4  # the switches are in the record
    assert max(m.vx_mps for m in moving) > 0.2  # it was driving, not standing still
    dv, dw = max_steps(moving)
    print(f"largest command step across the run: {dv:.4f} m/s, {dw:.4f} rad/s "
          f"(ramp limits per 20 ms: {STEP_V}, {STEP_W})")
    assert dv <= STEP_V * SLACK + 1e-9 and dw <= STEP_W * SLACK + 1e-9


def test_dead_unknown_and_silent_controllers_are_refused(stack) -> None:
    processes, bus, rig, watch, procs = stack
    processes.start("control-selector")
    _wait_ready(bus, watch, ("smc", "baseline"))
    for name, why in (("ghost", "not alive"), ("Not A Name", "valid key chunk")):
        reply = _select(bus, name)
        assert not reply.ok and why in reply.message, reply.message
    # the command-line tool gives the same answer and a failing exit status
    env = {**os.environ}
    out = subprocess.run([sys.executable, "-m", "retrace", "control", "use", "ghost"], env=env, cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and "not alive" in out.stdout
    out = subprocess.run([sys.executable, "-m", "retrace", "control", "use", "baseline"], env=env, cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    # a controller that is killed is no longer selectable
    procs["smc"].send_signal(signal.SIGKILL)
    procs["smc"].wait()
    assert wait_for(lambda: not _select(bus, "smc").ok, 10)
    # and an explicit stop is always accepted and sends a zero
    t = time.monotonic()
    assert _select(bus, "none").ok
    assert wait_for(lambda: any(m.vx_mps == 0 and m.source == "control_selector" for _, m in rig.commands(t)), 2)


def test_sigkill_of_the_active_controller_sends_an_explicit_zero(stack) -> None:
    processes, bus, rig, watch, procs = stack
    processes.start("control-selector")
    _wait_ready(bus, watch, ("smc", "baseline"))
    assert wait_for(lambda: _select(bus, "smc").ok, 5)  # the selector may see the candidates a little later
    assert wait_for(lambda: any(m.source == "smc" and m.vx_mps > 0.1 for _, m in rig.commands()), 10)
    t_kill = time.monotonic()
    procs["smc"].send_signal(signal.SIGKILL)
    assert wait_for(lambda: any(m.source == "control_selector" for _, m in rig.commands(t_kill)), 2)
    (t_zero, zero) = next((t, m) for t, m in rig.commands(t_kill) if m.source == "control_selector")
    print(f"\nSIGKILL of the active controller → explicit zero on cmd_vel after {(t_zero - t_kill) * 1e3:.1f} ms")
    assert zero.vx_mps == 0.0 and zero.omega_radps == 0.0
    assert t_zero - t_kill < 0.25
    time.sleep(0.3)
    assert not any(m.source == "smc" for t, m in rig.commands(t_zero))  # nothing from the dead one after
    assert rig.active[-1].name == ""


def test_a_frozen_active_controller_is_replaced_by_an_explicit_zero(stack) -> None:
    """SIGSTOP keeps the liveliness token (a hung process): the input timeout catches it."""
    processes, bus, rig, watch, procs = stack
    processes.start("control-selector", "--input-timeout-s", "0.1")
    _wait_ready(bus, watch, ("smc", "baseline"))
    assert wait_for(lambda: _select(bus, "smc").ok, 5)  # the selector may see the candidates a little later
    assert wait_for(lambda: any(m.source == "smc" for _, m in rig.commands()), 10)
    t_stop = time.monotonic()
    procs["smc"].send_signal(signal.SIGSTOP)
    try:
        assert wait_for(lambda: any(m.source == "control_selector" for _, m in rig.commands(t_stop)), 2)
        t_zero = next(t for t, m in rig.commands(t_stop) if m.source == "control_selector")
        print(f"\nSIGSTOP of the active controller → explicit zero after {(t_zero - t_stop) * 1e3:.1f} ms")
        assert t_zero - t_stop < 0.25
        stopped = [m for _, m in rig.commands(t_zero + 0.05)]
        assert all(m.source == "control_selector" for m in stopped)  # nothing forwarded while stalled
    finally:
        procs["smc"].send_signal(signal.SIGCONT)
    # once it publishes again it is forwarded again, still the selected one (a hiccup is not a failure)
    t_cont = time.monotonic()
    assert wait_for(lambda: any(m.source == "smc" for _, m in rig.commands(t_cont)), 5)


def test_failover_to_the_standby_named_on_the_command_line(stack) -> None:
    processes, bus, rig, watch, procs = stack
    processes.start("control-selector", "--fallback", "baseline", "--initial", "smc")
    _wait_ready(bus, watch, ("smc", "baseline"))
    assert wait_for(lambda: any(m.source == "smc" for _, m in rig.commands()), 15)  # --initial took effect
    t_kill = time.monotonic()
    procs["smc"].send_signal(signal.SIGKILL)
    t_fb = _first_from(rig, "baseline", t_kill)
    assert t_fb is not None and t_fb - t_kill < 0.25
    assert wait_for(lambda: rig.active and rig.active[-1].name == "baseline", 3)
    after = [m for _, m in rig.commands(t_kill - 0.5) if m.source in ("smc", "baseline")]
    dv, dw = max_steps(after)
    # the failover is bumpless too, within a wider slack: the standby last saw the applied command
    # a few ticks before the kill (still 7× below a jump, and far inside the Jackal's own limits)
    assert dv <= STEP_V * FAILOVER_SLACK + 1e-9 and dw <= STEP_W * FAILOVER_SLACK + 1e-9


def test_stale_inputs_make_every_controller_command_zero(stack) -> None:
    processes, bus, rig, watch, _ = stack
    processes.start("control-selector", "--initial", "smc")
    _wait_ready(bus, watch, ("smc", "baseline"))
    assert wait_for(lambda: watch.last["smc"].vx_mps > 0.1, 15)
    rig.publishing.clear()  # odometry and reference stop; the last ones age past 0.2 s
    assert wait_for(lambda: watch.last["smc"].vx_mps == 0 and watch.last["baseline"].vx_mps == 0, 3)


def test_old_reference_and_absurd_odometry_give_zero_with_a_logged_reason(stack) -> None:
    processes, _, rig, watch, procs = stack
    _wait_ready_controllers_only(watch)
    # not selected, a controller's output stays one ramp step from the applied (zero) command
    moving = lambda: watch.last["smc"].vx_mps > 0.01  # noqa: E731
    assert wait_for(moving, 15)
    rig.reference_age_s = 5.0  # a reference far in the past
    assert wait_for(lambda: watch.last["smc"].vx_mps == 0.0 and watch.last["baseline"].vx_mps == 0.0, 5)
    rig.reference_age_s = 0.0
    assert wait_for(moving, 5)  # recovers on fresh input
    rig.absurd_odometry = True
    assert wait_for(lambda: watch.last["smc"].vx_mps == 0.0 and watch.last["baseline"].vx_mps == 0.0, 5)
    rig.absurd_odometry = False
    assert wait_for(moving, 5)
    log = processes.log_of(procs["smc"])
    assert "reference is +5." in log or "reference is +4.9" in log, log[-2000:]
    assert "beyond the plausible bound" in log


def test_gains_are_set_at_run_time_and_validated(stack) -> None:
    _, bus, _, watch, _ = stack
    _wait_ready_controllers_only(watch)
    key = bus.keys.service_pattern("gains", kind="controller", name="smc")
    (reply,) = bus.request(key, messages.ServiceReply, payload=pack_params({"k1": "12.5", "lambda2": "2.0"}),
                           timeout_s=3)
    assert reply.ok and float(reply.values["k1"]) == 12.5
    (reply,) = bus.request(key, messages.ServiceReply, payload=pack_params({"catch_up_fraction": "0.1"}),
                           timeout_s=3)
    assert reply.ok and float(reply.values["catch_up_fraction"]) == 0.1  # a command limit, set alongside
    for bad in ({"k1": "-3"}, {"k1": "nan"}, {"warp": "9"}, {"tau1": "fast"}, {"catch_up_fraction": "2"},
                {"max_speed_mps": "-1"}):
        (reply,) = bus.request(key, messages.ServiceReply, payload=pack_params(bad), timeout_s=3)
        assert not reply.ok, bad
    (reply,) = bus.request(key, messages.ServiceReply, timeout_s=3)
    assert float(reply.values["k1"]) == 12.5 and float(reply.values["lambda2"]) == 2.0  # unchanged by refusals
    assert float(reply.values["catch_up_fraction"]) == 0.1 and float(reply.values["max_speed_mps"]) == 0.35
    out = subprocess.run([sys.executable, "-m", "retrace", "control", "set", "baseline", "k_beta=2"],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and "stability" in out.stdout


def _wait_ready_controllers_only(watch) -> None:
    assert wait_for(lambda: all(n in watch.last for n in ("smc", "baseline")), 30)


def test_a_tool_started_before_the_selector_gets_its_answer(processes, bus) -> None:
    """`retrace control use` asks until someone answers (within its timeout): started before the
    selector exists, it is answered once the selector is up, instead of failing at once."""
    tool = subprocess.Popen([sys.executable, "-m", "retrace", "control", "--timeout-s", "30", "use", "none"],
                            env={**os.environ}, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(1.0)
        assert tool.poll() is None, tool.communicate()[0]  # no selector yet: still asking
        processes.start("control-selector")
        out, _ = tool.communicate(timeout=60)
        assert tool.returncode == 0 and "ok: active: none" in out, out
    finally:
        if tool.poll() is None:
            tool.kill()
            tool.wait()
