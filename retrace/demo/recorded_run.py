"""What a demo run's recordings hold, as arrays: ground truth, odometry, commands sent to the
driver, planner references, states and corrections. Times are seconds from the run's first
ground-truth stamp (the simulator's clock), so teach and repeat each start at 0.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from retrace import messages
from retrace.bus import keys
from retrace.core.metrics.trajectory import Commands, Trajectory
from retrace.recording.reader import RecordingReader

STREAMS = {
    keys.SIM_GROUND_TRUTH: messages.GroundTruth,
    keys.ODOM: messages.WheelOdometry,
    keys.CMD_VEL: messages.VelocityCommand,
    keys.PLANNER_REFERENCE: messages.Reference,
    keys.PLANNER_STATE: messages.PlannerState,
    keys.PLANNER_CORRECTION: messages.Correction,
}


@dataclasses.dataclass
class RecordedRun:
    """Decoded messages of one run by stream (relative key), in stamp order."""

    t0_ns: int
    streams: dict[str, list[messages.Message]]
    problems: list[str]

    def t_s(self, stream: str) -> np.ndarray:
        """Stamps of a stream in seconds from t0."""
        return np.array([(m.stamp_ns - self.t0_ns) / 1e9 for m in self.streams.get(stream, [])])

    def trajectory(self, stream: str = keys.SIM_GROUND_TRUTH) -> Trajectory:
        """Poses of a pose stream (ground truth, odometry or references) as a Trajectory."""
        items = self.streams.get(stream, [])
        if not items:
            raise ValueError(f"the recording has no {stream} messages")
        t = self.t_s(stream)
        keep = np.concatenate(([True], np.diff(t) > 0))  # strictly increasing times
        arr = np.array([(m.x_m, m.y_m, m.yaw_rad) for m in items])[keep]  # type: ignore[attr-defined]
        return Trajectory(t[keep], arr[:, 0], arr[:, 1], np.unwrap(arr[:, 2]))

    def commands(self) -> Commands | None:
        """Velocity commands that reached the driver's key, or None if none were recorded."""
        items = self.streams.get(keys.CMD_VEL, [])
        if not items:
            return None
        return Commands(self.t_s(keys.CMD_VEL), np.array([m.vx_mps for m in items]),  # type: ignore[attr-defined]
                        np.array([m.omega_radps for m in items]))  # type: ignore[attr-defined]

    def first_state_time(self, state: str) -> float | None:
        """When the planner first reported ``state`` (seconds from t0), or None."""
        for m in self.streams.get(keys.PLANNER_STATE, []):
            if m.state == state:  # type: ignore[attr-defined]
                return (m.stamp_ns - self.t0_ns) / 1e9
        return None


def load_recorded_run(path: str | Path) -> RecordedRun:
    """Read and decode the demo streams of one MCAP recording (other channels are skipped)."""
    reader = RecordingReader(path)
    streams: dict[str, list[messages.Message]] = {name: [] for name in STREAMS}
    problems: list[str] = []

    def relative(topic: str) -> str:
        parts = topic.split("/", 2)
        return parts[2] if len(parts) == 3 and parts[0] == keys.ROOT else topic

    for record in reader.messages(want=lambda ch: relative(ch.topic) in STREAMS):
        stream = relative(record.topic)
        try:
            streams[stream].append(messages.decode(STREAMS[stream], record.data))
        except messages.MessageError as exc:
            problems.append(f"{record.topic}: {exc}")
    problems += [str(p) for p in reader.problems]
    for items in streams.values():
        items.sort(key=lambda m: m.stamp_ns)
    truth = streams[keys.SIM_GROUND_TRUTH]
    if not truth:
        raise ValueError(f"{path}: no ground truth recorded ({len(problems)} problems)")
    return RecordedRun(truth[0].stamp_ns, streams, problems)
