"""A run's health, from what its processes counted: the real-time factor it achieved, the
pipeline's lag, watchdog trips, commands refused as stale, frames published, taken and skipped.

Built from the processes' status replies at the end of a phase (``RunHealth.from_statuses``),
so the table and the JSON say whether a "stable" run was a clean one. Pure.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from typing import Any

from retrace import messages


def _lag(info: Mapping[str, str], key: str) -> tuple[float, float] | None:
    text = info.get(key)
    if not text:
        return None
    try:
        p50, p99 = (float(v) for v in text.split("/"))
    except ValueError:
        return None
    return p50, p99


@dataclasses.dataclass(frozen=True)
class RunHealth:
    """What went wrong, or did not, in one phase (teach or repeat) of a simulated run."""

    real_time_factor: float | None = None
    command_lag_ms: tuple[float, float] | None = None  # p50, p99: MCU odometry → its command at the driver
    frame_lag_ms: tuple[float, float] | None = None  # p50, p99: frame stamp → the planner's odometry then
    watchdog_trips: int = 0
    stale_commands_refused: int = 0  # by the driver and the selector (too old or from the future)
    rejected_commands: int = 0  # by the driver, for any reason
    zero_commands: int = 0  # the active controller's commands of zero for a reason (stale, missing input)
    selector_stalls: int = 0
    frames_published: int = 0  # by the camera
    frames_received: int = 0  # by the planner
    frames_taken: int = 0  # judged or ignored by the planner
    frames_late: int = 0
    frames_skipped: int = 0
    frames_dropped: int = 0  # pushed out of the planner's input queue
    lockstep: bool = False
    lockstep_holds: int = 0
    lockstep_timeouts: int = 0
    clock_jumps_held: int = 0
    inputs_dropped: int = 0  # messages pushed out of any process's input queue (a flood, a stall)
    messages_rejected: int = 0  # payloads that did not decode
    processes: int = 0

    @classmethod
    def from_statuses(cls, statuses: Iterable[messages.ProcessStatus], active_controller: str = "") -> RunHealth:
        """Health from every process's status reply."""
        fields: dict[str, Any] = {"processes": 0}
        held = dropped = rejected = 0
        for status in statuses:
            fields["processes"] += 1
            c, info = status.counters, status.info
            held += c.get("clock_jumps_held", 0)
            dropped += sum(v for k, v in c.items() if k.endswith("_dropped"))
            rejected += c.get("rejected", 0)
            if status.kind == "sim":
                rtf = info.get("real_time_factor")
                fields["real_time_factor"] = float(rtf) if rtf else None
                fields["command_lag_ms"] = _lag(info, "jackal_driver_lag_ms") or _lag(info, "cmd_vel_lag_ms")
                fields["lockstep"] = bool(info.get("lockstep"))
                fields["lockstep_holds"] = c.get("holds", 0)
                fields["lockstep_timeouts"] = c.get("lockstep_timeouts", 0)
            elif status.kind == "jackal_driver":
                fields["watchdog_trips"] = c.get("watchdog_trips", 0)
                fields["rejected_commands"] = c.get("rejected_commands", 0)
                fields["stale_commands_refused"] = (fields.get("stale_commands_refused", 0)
                                                    + c.get("stale_commands_refused", 0)
                                                    + c.get("future_commands_refused", 0))
            elif status.kind == "control_selector":
                fields["selector_stalls"] = c.get("stalls", 0)
                fields["stale_commands_refused"] = (fields.get("stale_commands_refused", 0)
                                                    + c.get("stale_commands_refused", 0)
                                                    + c.get("future_commands_refused", 0))
            elif status.kind == "camera":
                fields["frames_published"] = c.get("frames", 0)
            elif status.kind == "planner":
                fields["frames_received"] = c.get("frames_received", 0)
                fields["frames_taken"] = c.get("frames_judged", 0) + c.get("frames_ignored", 0)
                fields["frames_late"] = c.get("frames_late", 0)
                fields["frames_skipped"] = c.get("frames_skipped", 0)
                fields["frames_dropped"] = c.get("camera_image_dropped", 0)
                fields["frame_lag_ms"] = _lag(info, "frame_lag_ms")
            elif status.kind == "controller" and status.name == active_controller:
                fields["zero_commands"] = c.get("zero_commands", 0)
        fields.update(clock_jumps_held=held, inputs_dropped=dropped, messages_rejected=rejected)
        return cls(**fields)

    @property
    def problems(self) -> list[str]:
        """What a reader of the table must know about this run (empty: a clean run)."""
        out = []
        if self.watchdog_trips:
            out.append(f"driver watchdog tripped {self.watchdog_trips}×")
        if self.stale_commands_refused:
            out.append(f"{self.stale_commands_refused} stale commands refused")
        if self.selector_stalls:
            out.append(f"selector stalled {self.selector_stalls}×")
        if self.frames_skipped or self.frames_dropped:
            out.append(f"{self.frames_skipped + self.frames_dropped} frames not taken")
        if self.lockstep_timeouts:
            out.append(f"lockstep gave up waiting {self.lockstep_timeouts}×")
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-able fields plus the problems."""
        return {**dataclasses.asdict(self), "problems": self.problems}


def format_health(phase: str, health: RunHealth) -> str:
    """One paragraph for the terminal: the run's pace, lag, and whatever went wrong."""

    def lag(value: tuple[float, float] | None) -> str:
        return "—" if value is None else f"{value[0]:.0f}/{value[1]:.0f} ms"

    rtf = "—" if health.real_time_factor is None else f"{health.real_time_factor:.2f}×"
    lines = [
        f"{phase} health: real-time factor {rtf}"
        f"{' (lockstep: ' + str(health.lockstep_holds) + ' holds)' if health.lockstep else ''}; "
        f"lag p50/p99 in sim time: odometry → command {lag(health.command_lag_ms)}, "
        f"frame → planner {lag(health.frame_lag_ms)}",
        f"  frames: {health.frames_published} published, {health.frames_received} received, "
        f"{health.frames_taken} taken ({health.frames_late} late, {health.frames_skipped} skipped, "
        f"{health.frames_dropped} dropped); driver watchdog trips {health.watchdog_trips}, stale commands "
        f"refused {health.stale_commands_refused}, commands rejected {health.rejected_commands}",
    ]
    if health.inputs_dropped or health.messages_rejected or health.clock_jumps_held:
        lines.append(f"  refused from outside the loop: {health.inputs_dropped} messages dropped from input "
                     f"queues, {health.messages_rejected} undecodable, {health.clock_jumps_held} absurd clock "
                     "messages ignored")
    problems = health.problems
    lines.append(f"  FLAGGED: {'; '.join(problems)}" if problems else "  clean: nothing refused, tripped or lost")
    return "\n".join(lines)
