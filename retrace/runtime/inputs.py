"""A process loop's inputs: each key its own bounded queue with a policy, one wake-up for all.

Zenoh's receive thread only appends the raw payload to the input's queue (no decoding), so a
flood on one key costs little and cannot push another key's messages out or hold them up: a
latest-only input (commands, images) keeps its newest message, a FIFO input (odometry) its
``capacity`` newest, and what either drops is counted (``<name>_dropped``). The loop decodes what
it takes; a payload that does not decode is counted as ``rejected`` and logged, like the Bus does.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import threading
from typing import Generic, TypeVar

import zenoh

from retrace import messages
from retrace.bus.session import Bus

M = TypeVar("M", bound=messages.Message)
log = logging.getLogger("retrace.inputs")


@dataclasses.dataclass(frozen=True)
class QueuePolicy:
    """How many messages an input keeps before it drops the oldest (1: latest only)."""

    capacity: int

    def __post_init__(self) -> None:
        if self.capacity < 1:
            raise ValueError("an input queue holds at least one message")


LATEST = QueuePolicy(1)


def fifo(capacity: int) -> QueuePolicy:
    """A bounded first-in first-out queue (drops the oldest when full)."""
    return QueuePolicy(capacity)


class Input(Generic[M]):
    """One subscribed key's queue of (payload, key) in arrival order."""

    def __init__(self, inputs: Inputs, name: str, cls: type[M], policy: QueuePolicy) -> None:
        self.name, self.cls, self.policy = name, cls, policy
        self._inputs = inputs
        self._queue: collections.deque[tuple[bytes, str]] = collections.deque()
        self.dropped = 0

    def _put(self, payload: bytes, key: str) -> None:  # zenoh thread, under the inputs' lock
        if len(self._queue) >= self.policy.capacity:
            self._queue.popleft()
            self.dropped += 1
            self._inputs.bus.counters.add(f"{self.name}_dropped")
        self._queue.append((payload, key))

    def take_all(self) -> list[M]:
        """Every valid message queued now, oldest first (invalid ones are counted and skipped)."""
        with self._inputs.cond:
            raw, self._queue = list(self._queue), collections.deque()
        return [m for m, _ in self._decoded(raw)]

    def take_all_with_keys(self) -> list[tuple[M, str]]:
        """Like take_all, with the key each message came on."""
        with self._inputs.cond:
            raw, self._queue = list(self._queue), collections.deque()
        return self._decoded(raw)

    def _decoded(self, raw: list[tuple[bytes, str]]) -> list[tuple[M, str]]:
        out = []
        counters = self._inputs.bus.counters
        for payload, key in raw:
            counters.add("received")
            try:
                out.append((messages.decode(self.cls, payload), key))
            except messages.MessageError as exc:
                counters.add("rejected")
                self._inputs.bus.limited_log.warning(f"rejected {self.name}", "rejected a message on %s: %s "
                                                     "(rejected so far: %d)", key, exc, counters["rejected"])
        return out

    def __len__(self) -> int:
        with self._inputs.cond:
            return len(self._queue)


class LatestPerKey(Input[M]):
    """A key expression's newest message per key (``cmd_vel/*``: each controller's own), so a
    flood on one key pushes no other key's message out; at most ``policy.capacity`` keys."""

    def __init__(self, inputs: Inputs, name: str, cls: type[M], policy: QueuePolicy) -> None:
        super().__init__(inputs, name, cls, policy)
        self._newest: dict[str, bytes] = {}

    def _put(self, payload: bytes, key: str) -> None:  # zenoh thread, under the inputs' lock
        if key in self._newest:
            self.dropped += 1  # superseded before the loop took it
            self._inputs.bus.counters.add(f"{self.name}_dropped")
        elif len(self._newest) >= self.policy.capacity:
            self._inputs.bus.counters.add(f"{self.name}_too_many_keys")
            return
        self._newest[key] = payload

    def take_all_with_keys(self) -> list[tuple[M, str]]:
        with self._inputs.cond:
            raw, self._newest = [(p, k) for k, p in self._newest.items()], {}
        return self._decoded(raw)

    def take_all(self) -> list[M]:
        return [m for m, _ in self.take_all_with_keys()]

    def __len__(self) -> int:
        with self._inputs.cond:
            return len(self._newest)


class Inputs:
    """The inputs of one loop, sharing one condition to wait on."""

    def __init__(self, bus: Bus) -> None:
        self.bus = bus
        self.cond = threading.Condition()
        self._arrived = False

    def add(self, stream: str, cls: type[M], policy: QueuePolicy, *, name: str | None = None,
            absolute: bool = False, per_key: bool = False) -> Input[M]:
        """Subscribe ``stream`` (a key expression, relative to the robot unless ``absolute``);
        ``per_key``: keep the newest message of each key it matches (up to ``policy.capacity`` keys)."""
        key = stream if absolute else self.bus.keys.data(stream)
        kind = LatestPerKey if per_key else Input
        queue: Input[M] = kind(self, name or stream.replace("/", "_").replace("*", "any"), cls, policy)

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            payload = sample.payload.to_bytes()
            with self.cond:
                queue._put(payload, str(sample.key_expr))
                self._arrived = True
                self.cond.notify_all()

        self.bus.keep(self.bus.session.declare_subscriber(key, zenoh.handlers.Callback(on_sample, indirect=False)))
        return queue

    def wait(self, timeout_s: float) -> bool:
        """Block until something arrived since the last wait (or the timeout); True if it did."""
        with self.cond:
            if not self._arrived:
                self.cond.wait(timeout_s)
            arrived, self._arrived = self._arrived, False
            return arrived

    def wake(self) -> None:
        """Make a waiting loop look at its inputs (shutdown, a timer)."""
        with self.cond:
            self._arrived = True
            self.cond.notify_all()
