"""A process as a declared node: what it reads and writes, in one place, and a runtime that holds
it to that.

Each process folder's ``node.py`` opens with a :class:`NodeSpec`: its name (the folder, the
``retrace`` command with ``_`` for ``-``, the kind ``retrace status`` shows), its inputs (key,
message type, queue policy, whether they come in stamp order), its outputs (key, message type,
expected rate), its parameters (the command's options) and its services. ``retrace graph`` and
the launch check of ``retrace up`` read the specs without starting anything
(``retrace.processes.node_specs``); :class:`Node` runs one: it is the process's
:class:`~retrace.runtime.process.ProcessRuntime` (status, liveliness, logging, shutdown), opens
only the publishers and subscriptions its spec declares (a key that is not declared is an error
at start, not a silent edge), and owns the loop (:meth:`Node.run`): it waits on the queued
inputs, delivers each message to its handler, the stamp-ordered inputs in stamp order
(:class:`~retrace.runtime.stamp_order.StampOrder`), then calls the node's tick.

Keys are relative to the robot's namespace and may hold ``{name}`` (the instance name:
``cmd_vel/{name}``) or ``{OPTION}`` (an option's value; a list option gives a key per item, and
``default`` when it is empty: the recorder's ``{keys}``).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
from collections.abc import Callable, Iterable
from typing import Any

import zenoh

from retrace import messages
from retrace.bus.session import Latest, Publisher
from retrace.runtime.inputs import Input, Inputs, QueuePolicy
from retrace.runtime.process import ProcessRuntime
from retrace.runtime.stamp_order import StampOrder

_FIELD = re.compile(r"\{(\w+)\}")


@dataclasses.dataclass(frozen=True)
class When:
    """A port that exists only with some options: ``text`` says which (``with --direct``),
    ``test`` decides it from the parsed options."""

    text: str
    test: Callable[[argparse.Namespace], bool]


def option(dest: str, text: str | None = None) -> When:
    """A port that exists while option ``dest`` is set (true, non-empty)."""
    return When(text or f"with --{dest.replace('_', '-')}", lambda args: bool(getattr(args, dest, None)))


SIM_TIME = option("sim_time")


@dataclasses.dataclass(frozen=True)
class InputSpec:
    """A key (expression) a node reads.

    ``policy``: the queue its loop takes from (None: a callback on the receiving thread, or, for
    ``latest=True``, a latest-only subscription the node reads when it wants). ``per_key``: the
    newest message of each key the expression matches. ``ordered``: delivered in stamp order with
    the node's other ordered inputs. ``optional``: the node runs without any producer (a launch with
    none is not refused)."""

    key: str
    message: type[messages.Message] | None  # None: any payload (recorder, viewer)
    about: str = ""
    policy: QueuePolicy | None = None
    per_key: bool = False
    latest: bool = False
    ordered: bool = False
    optional: bool = False
    when: When | None = None
    default: tuple[str, ...] = ()  # the keys of an empty list option
    queue_name: str = ""  # what its counters are called (``<queue_name>_dropped``; default from the key)
    by_runtime: bool = False  # every node's (sim/clock): the runtime's, not the node's own


@dataclasses.dataclass(frozen=True)
class OutputSpec:
    """A key a node publishes, with its expected rate. ``tools``: read by people and tools
    (status, echo, view, record), not necessarily by another process: a launch where no process
    reads it is not refused."""

    key: str
    message: type[messages.Message] | None  # None: any (a replay publishes what it recorded)
    rate: str
    about: str = ""
    command: bool = False  # real-time priority (commands and the references they answer)
    tools: bool = False
    when: When | None = None
    default: tuple[str, ...] = ()
    by_runtime: bool = False  # every node's (log lines, pace reports): the runtime's, not the node's own


@dataclasses.dataclass(frozen=True)
class ServiceSpec:
    """A request/reply service a node answers (a ServiceReply), on ``key`` under the namespace."""

    key: str
    about: str
    asked_by: str


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One process: its name, ports, parameters and services."""

    name: str
    about: str
    parser: Callable[[], argparse.ArgumentParser]
    inputs: tuple[InputSpec, ...] = ()
    outputs: tuple[OutputSpec, ...] = ()
    services: tuple[ServiceSpec, ...] = ()
    #: The ``retrace`` command (default: the name with ``-`` for ``_``); a kind that has two
    #: commands (the planner: teach, repeat) says which.
    command: str = ""
    kind: str = ""
    #: Joins lockstep simulation under --sim-time: reports on ``sim/pace/{name}``.
    paced: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "command", self.command or self.name.replace("_", "-"))
        object.__setattr__(self, "kind", self.kind or self.name)
        runtime_outputs = [OutputSpec("@log/{kind}/{name}", messages.LogRecord, "per log line",
                                      "the process's log lines", tools=True, by_runtime=True)]
        if self.paced:
            runtime_outputs.append(OutputSpec("sim/pace/{name}", messages.Pace, "on change, 2 Hz",
                                              "where it stands, for a lockstep simulator", when=SIM_TIME,
                                              by_runtime=True))
        runtime_inputs = [InputSpec("sim/clock", messages.Clock, "simulation time", when=SIM_TIME, by_runtime=True)]
        object.__setattr__(self, "outputs", (*self.outputs, *runtime_outputs))
        object.__setattr__(self, "inputs", (*self.inputs, *runtime_inputs))
        for ports in (self.inputs, self.outputs):
            keys = [p.key for p in ports]
            if len(set(keys)) != len(keys):
                raise ValueError(f"node {self.name}: a key is declared twice")

    def input(self, key: str) -> InputSpec:
        """The declared input on ``key`` (its template, as written in the spec)."""
        for spec in self.inputs:
            if spec.key == key:
                return spec
        raise KeyError(f"node {self.name} declares no input {key!r} (inputs: {', '.join(i.key for i in self.inputs)})")

    def output(self, key: str) -> OutputSpec:
        """The declared output on ``key`` (its template, as written in the spec)."""
        for spec in self.outputs:
            if spec.key == key:
                return spec
        raise KeyError(f"node {self.name} declares no output {key!r} "
                       f"(outputs: {', '.join(o.key for o in self.outputs)})")

    def resolve(self, args: argparse.Namespace, name: str | None = None) -> ResolvedNode:
        """The concrete ports of an instance started with ``args`` (and named ``name``)."""
        instance = name or getattr(args, "name", None) or self.name
        given: set[str] = set()  # keys an option on the command line gave (not a default)

        def keys(port: InputSpec | OutputSpec) -> list[str]:
            out = expand(port.key, args, instance, self.kind)
            if not out:
                return list(port.default)
            if any(f not in ("name", "kind") for f in _FIELD.findall(port.key)):
                given.update(out)
            return out

        inputs = tuple((p, k) for p in self.inputs if _exists(p.when, args) for k in keys(p))
        outputs = tuple((p, k) for p in self.outputs if _exists(p.when, args) for k in keys(p))
        return ResolvedNode(self, instance, inputs, outputs, frozenset(given))


@dataclasses.dataclass(frozen=True)
class ResolvedNode:
    """A node instance's ports with concrete keys: (spec, key) pairs."""

    spec: NodeSpec
    name: str
    inputs: tuple[tuple[InputSpec, str], ...]
    outputs: tuple[tuple[OutputSpec, str], ...]
    #: Keys of an option given on the command line (``record odom camera/image``), not its default.
    given: frozenset[str] = frozenset()


def _exists(when: When | None, args: argparse.Namespace) -> bool:
    return when is None or when.test(args)


def expand(template: str, args: argparse.Namespace | None, name: str, kind: str,
           default: Iterable[str] = ()) -> list[str]:
    """The keys of ``template`` for one instance: ``{name}``, ``{kind}`` and ``{OPTION}`` filled in
    (a list option: one key per item; an empty one: ``default``)."""
    fields = _FIELD.findall(template)
    values: dict[str, list[str]] = {"name": [name], "kind": [kind]}
    for field in fields:
        if field in values:
            continue
        value = getattr(args, field, None) if args is not None else None
        items = [str(v) for v in value] if isinstance(value, list | tuple) else ([] if value in (None, "") else
                                                                                 [str(value)])
        if not items:
            return list(default)
        values[field] = items
    keys = [template]
    for field in fields:
        keys = [k.replace("{" + field + "}", v, 1) for k in keys for v in values[field]]
    return keys


def pattern(template: str, default: Iterable[str] = ()) -> list[str]:
    """The key expressions a template may stand for in any instance (``cmd_vel/{name}`` →
    ``cmd_vel/*``; an option's keys: its default, or ``**``)."""
    if any(f not in ("name", "kind") for f in _FIELD.findall(template)):
        return list(default) or ["**"]
    return [_FIELD.sub("*", template)]


def shown(template: str) -> str:
    """A template as documents show it: ``cmd_vel/{name}`` → ``cmd_vel/<name>``."""
    return _FIELD.sub(lambda m: f"<{m.group(1)}>", template)


def intersects(a: str, b: str) -> bool:
    """Whether two (relative) key expressions can match a common key."""
    try:
        return zenoh.KeyExpr(a).intersects(zenoh.KeyExpr(b))
    except zenoh.ZError:
        return a == b


class Node(ProcessRuntime):
    """A running node: the process runtime, held to its spec, with the loop that feeds it."""

    def __init__(self, spec: NodeSpec, args: argparse.Namespace) -> None:
        args.name = args.name or spec.name
        super().__init__(spec.kind, args)
        self.spec, self.args = spec, args
        self.ports = spec.resolve(args, self.name)
        self.inputs = Inputs(self.bus)
        self._queued: list[tuple[InputSpec, Input[Any], Callable[..., None]]] = []
        self._order: Any = None

    # ------------------------------------------------------------------ ports
    def _key(self, port: InputSpec | OutputSpec) -> str:
        if not _exists(port.when, self.args):
            raise ValueError(f"{port.key} exists only {port.when.text if port.when else ''}")
        keys = expand(port.key, self.args, self.name, self.kind, port.default)
        if len(keys) != 1:
            raise ValueError(f"{port.key} stands for {len(keys)} keys here: use keys_of()")
        return keys[0]

    def keys_of(self, key: str) -> list[str]:
        """The concrete keys of a declared input or output template (a list option gives several)."""
        try:
            port: InputSpec | OutputSpec = self.spec.input(key)
        except KeyError:
            port = self.spec.output(key)
        return expand(port.key, self.args, self.name, self.kind, port.default)

    def output(self, key: str) -> Publisher[Any]:
        """A publisher on the declared output ``key`` (a template: ``cmd_vel/{name}``)."""
        port = self.spec.output(key)
        if port.message is None:
            raise TypeError(f"{key} carries any message type: publish it raw")
        return self.bus.publisher(self._key(port), port.message, command=port.command)

    def subscribe(self, key: str, callback: Callable[..., None], *, with_key: bool = False,
                  in_arrival_order: bool = False) -> None:
        """``callback(message)`` on the receiving thread for each message on the declared input ``key``."""
        port = self.spec.input(key)
        assert port.message is not None, "an input of any type is subscribed raw"
        self.bus.subscribe(self._key(port), port.message, callback, with_key=with_key,
                           in_arrival_order=in_arrival_order)

    def subscribe_raw(self, key: str, callback: Callable[[str, bytes, str], None]) -> list[str]:
        """Untyped subscriptions to each key of the declared input ``key`` (recorder, viewer)."""
        out = []
        for concrete in self.keys_of(key):
            absolute = concrete if concrete.startswith("retrace/") else self.keys.data(concrete)
            self.bus.subscribe_raw(absolute, callback)
            out.append(concrete)
        return out

    def latest(self, key: str) -> Latest[Any]:
        """A latest-only subscription to the declared input ``key``, read with ``take()``."""
        port = self.spec.input(key)
        assert port.message is not None and port.latest, f"{key} is not declared latest-only"
        return self.bus.latest(self._key(port), port.message)

    def queue(self, key: str) -> Input[Any]:
        """The queue of the declared input ``key`` (its policy from the spec), for a loop of its own."""
        port = self.spec.input(key)
        assert port.message is not None and port.policy is not None, f"{key} is not declared with a queue"
        return self.inputs.add(self._key(port), port.message, port.policy, per_key=port.per_key,
                               name=port.queue_name or _queue_name(port.key))

    def queue_of(self, key: str, concrete: str, name: str) -> Input[Any]:
        """A queue on one ``concrete`` key inside the declared wildcard input ``key`` (the selector
        listens to ``cmd_vel/<name>`` of each controller it knows, one queue each)."""
        port = self.spec.input(key)
        assert port.message is not None and port.policy is not None, f"{key} is not declared with a queue"
        if not any(zenoh.KeyExpr(p).includes(zenoh.KeyExpr(concrete))
                   for p in expand(port.key, self.args, self.name, self.kind, port.default)):
            raise KeyError(f"{concrete} is not within the declared input {port.key!r}")
        return self.inputs.add(concrete, port.message, port.policy, name=name)

    # ------------------------------------------------------------------ the loop
    def on(self, key: str, handler: Callable[..., None]) -> None:
        """Deliver the declared queued input ``key`` to ``handler`` from :meth:`run`:
        ``handler(message)``, or ``handler(message, key)`` for a per-key input; the ordered inputs
        get their stamp order's events (see :meth:`in_stamp_order`)."""
        port = self.spec.input(key)
        if port.ordered:
            raise ValueError(f"{key} is stamp-ordered: give its handler to in_stamp_order()")
        self._queued.append((port, self.queue(key), handler))

    def in_stamp_order(self, handler: Callable[[Any], None], window_ns: int, max_waiting: int,
                       max_stamp_jump_ns: int | None = None) -> StampOrder[Any, Any]:
        """Deliver the two ordered inputs (odometry first, then frames, as the spec lists them) in
        stamp order: :meth:`run` gives ``handler`` each event (odometry at once, each frame once the
        odometry ``window_ns`` past it has come; see StampOrder)."""
        ordered = [p for p in self.spec.inputs if p.ordered]
        if len(ordered) != 2:
            raise ValueError(f"node {self.name}: stamp order takes two ordered inputs, odometry and frames")
        odometry, frames = (self.queue(p.key) for p in ordered)
        order: StampOrder[Any, Any] = StampOrder(odometry, frames, window_ns, max_waiting, self.counters, self.log,
                                                 max_stamp_jump_ns)
        self._order = (order, handler)
        return order

    def run(self, tick: Callable[[], None] | None = None, wait_s: float = 0.05) -> None:
        """Until stopped: wait for input (at most ``wait_s``), hand every queued message to its
        handler (in the spec's order of inputs, the stamp-ordered ones through their order), then
        ``tick()``."""
        while not self.stop_event.is_set():
            self.inputs.wait(wait_s)
            if self._order is not None:
                order, handler = self._order
                for event in order.take():
                    handler(event)
            for port, queue, handler in self._queued:
                if port.per_key:
                    for message, key in queue.take_all_with_keys():
                        handler(message, key)
                else:
                    for message in queue.take_all():
                        handler(message)
            if tick is not None:
                tick()


def _queue_name(template: str) -> str:
    """The counters' name of an input's queue (``<name>_dropped``)."""
    return shown(template).replace("/", "_").replace("*", "any").replace("<", "").replace(">", "")
