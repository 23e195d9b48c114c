"""A thin typed layer over a Zenoh session: publish/subscribe messages, latest-only frames,
request/reply, liveliness. Nothing here knows about robots.

Rules it enforces so that no process stalls (docs/zenoh-mcap.md §0): every subscription is either a
short callback or a ``RingChannel`` (never an unread FIFO); every declared object is kept on the
``Bus`` until it closes; every query is finalised; every decode failure is counted and logged
instead of raised into Zenoh's threads.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import os
import threading
import time
import weakref
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import zenoh

from retrace import messages
from retrace.bus.config import DEFAULT_LEASE_MS, BusConfig, build_zenoh_config
from retrace.bus.keys import Keys
from retrace.bus.log_limit import RateLimitedLog

log = logging.getLogger("retrace.bus")
M = TypeVar("M", bound=messages.Message)

#: Local rendezvous so that peers on one host find each other with multicast off: the first
#: process binds it, the rest connect to it and then meet directly by gossip.
DEFAULT_RENDEZVOUS = "tcp/127.0.0.1:7450"


class Counters:
    """Thread-safe message counters by name (``received``, ``published``, ``rejected`` …)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._values: collections.Counter[str] = collections.Counter()

    def add(self, name: str, n: int = 1) -> None:
        """Increase counter ``name`` by ``n``."""
        with self._lock:
            self._values[name] += n

    def snapshot(self) -> dict[str, int]:
        """A copy of every counter."""
        with self._lock:
            return dict(self._values)

    def __getitem__(self, name: str) -> int:
        with self._lock:
            return self._values[name]


class Publisher(Generic[M]):
    """Publishes one message type on one key; stamps sequence numbers if asked."""

    def __init__(self, bus: Bus, key: str, cls: type[M], publisher: zenoh.Publisher) -> None:
        self.key, self.cls = key, cls
        self._bus, self._pub = bus, publisher
        self._seq = 0
        self._lock = threading.Lock()

    def next_seq(self) -> int:
        """The next sequence number of this publisher (monotonic from 1, per process)."""
        with self._lock:
            self._seq += 1
            return self._seq

    def put(self, message: M) -> None:
        """Encode and publish ``message``; an invalid one is counted and raises MessageError."""
        try:
            payload = messages.encode(message)
        except messages.MessageError:
            self._bus.counters.add("publish_refused")
            raise
        self._pub.put(payload)
        self._bus.counters.add("published")

    @property
    def matched(self) -> bool:
        """Whether any subscriber currently matches this key."""
        return bool(self._pub.matching_status.matching)

    def wait_matched(self, timeout_s: float) -> bool:
        """Block until a subscriber matches (or the timeout); True if one did."""
        end = time.monotonic() + timeout_s
        while not self.matched:
            if time.monotonic() > end:
                return False
            time.sleep(0.005)
        return True


class Latest(Generic[M]):
    """Latest-only subscription (RingChannel(1)): a slow reader always gets the newest sample."""

    def __init__(self, bus: Bus, key: str, cls: type[M], sub: zenoh.Subscriber) -> None:
        self.key, self.cls = key, cls
        self._bus, self._sub = bus, sub

    def take(self, timeout_s: float | None = None) -> M | None:
        """The newest valid message, waiting up to ``timeout_s`` (None: don't wait)."""
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            sample = self._sub.try_recv()
            if sample is None:
                if end is None or time.monotonic() >= end:
                    return None
                time.sleep(0.001)
                continue
            message = self._bus._decode(self.cls, sample)
            if message is not None:
                return message


class Bus:
    """One Zenoh session of one process, scoped to one robot's namespace."""

    def __init__(self, robot: str, config: BusConfig | None = None, lossless: bool = False) -> None:
        self.keys = Keys(robot)
        # Simulation and replay (sim time) lose nothing: publishers wait for a congested link
        # (congestion control BLOCK) instead of dropping; a robot's commands drop rather than wait.
        self.congestion = zenoh.CongestionControl.BLOCK if lossless else zenoh.CongestionControl.DROP
        self.config = config or BusConfig()
        self.counters = Counters()
        self.session = _open_session(self.config)
        self.instance = str(self.session.zid())[:8]
        self._keep: list[Any] = []  # declared Zenoh objects live as long as the bus (pitfall 10)
        #: Keys this bus publishes and key expressions it subscribes to (shown by `retrace topic`).
        self.declared: dict[str, set[str]] = {"publishes": set(), "subscribes": set()}
        self.limited_log = RateLimitedLog(log)  # a flood of bad samples: a line a second per key
        self._closed = False
        _OPEN.add(self)

    # ---------------------------------------------------------------- publish / subscribe
    def publisher(
        self, stream: str, cls: type[M], *, command: bool = False, absolute: bool = False, droppable: bool = False
    ) -> Publisher[M]:
        """A typed publisher on ``stream``, express (sent at once, not batched: at retrace's rates a
        batch costs a timer and a thread wake-up per message, about 3× the CPU of sending it),
        unless the bus is ``batched`` (a burst of thousands a second: batching costs far less).
        ``command=True``: real-time priority. Congestion control DROP, or BLOCK on a lossless bus unless
        ``droppable`` (log lines: a process must never wait to say something)."""
        key = stream if absolute else self.keys.data(stream)
        encoding = zenoh.Encoding("application/msgpack").with_schema(cls.schema_name())
        priority = zenoh.Priority.REAL_TIME if command else zenoh.Priority.DATA
        congestion = zenoh.CongestionControl.DROP if droppable else self.congestion
        pub = self.session.declare_publisher(key, encoding=encoding, congestion_control=congestion,
                                             priority=priority, express=not self.config.batched)
        self._keep.append(pub)
        self.declared["publishes"].add(key)
        return Publisher(self, key, cls, pub)

    def subscribe(
        self,
        stream: str,
        cls: type[M],
        callback: Callable[[M], None],
        *,
        absolute: bool = False,
        with_key: bool = False,
        in_arrival_order: bool = False,
    ) -> None:
        """Call ``callback(message)`` (or ``callback(message, key)``) for each valid sample.

        Runs on a Zenoh thread: keep the callback short. Invalid samples are counted as
        ``rejected`` and logged (rate-limited); exceptions in the callback are logged, never raised.
        zenoh-python calls each subscription's callback from its own Python thread, so samples of
        two subscriptions may be seen out of the order they arrived in; ``in_arrival_order`` runs
        the callback on the receiving thread itself, in arrival order across every subscription
        that asks for it (keep such a callback very short: it holds up the link).
        """
        key = stream if absolute else self.keys.data(stream)

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            message = self._decode(cls, sample)
            if message is None:
                return
            try:
                if with_key:
                    callback(message, str(sample.key_expr))  # type: ignore[call-arg]
                else:
                    callback(message)
            except Exception:
                self.counters.add("callback_errors")
                log.exception("callback for %s failed", sample.key_expr)

        handler = zenoh.handlers.Callback(on_sample, indirect=False) if in_arrival_order else on_sample
        self._keep.append(self.session.declare_subscriber(key, handler))
        self.declared["subscribes"].add(key)

    def subscribe_raw(self, key_expr: str, callback: Callable[[str, bytes, str], None]) -> None:
        """Untyped subscription for tools (echo, recorder): ``callback(key, payload, encoding)``."""

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            self.counters.add("received")
            try:
                callback(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
            except Exception:
                self.counters.add("callback_errors")
                log.exception("callback for %s failed", sample.key_expr)

        self._keep.append(self.session.declare_subscriber(key_expr, on_sample))
        self.declared["subscribes"].add(key_expr)

    def latest(self, stream: str, cls: type[M], *, absolute: bool = False) -> Latest[M]:
        """A latest-only subscription, for frames: read it with ``take()``."""
        key = stream if absolute else self.keys.data(stream)
        sub = self.session.declare_subscriber(key, zenoh.handlers.RingChannel(1))
        self._keep.append(sub)
        self.declared["subscribes"].add(key)
        return Latest(self, key, cls, sub)

    def _decode(self, cls: type[M], sample: zenoh.Sample) -> M | None:
        self.counters.add("received")
        try:
            return messages.decode(cls, sample.payload.to_bytes())
        except messages.MessageError as exc:
            self.counters.add("rejected")
            key = str(sample.key_expr)
            self.limited_log.warning(f"rejected {key}", "rejected a message on %s: %s (rejected so far: %d)",
                                     key, exc, self.counters["rejected"])
            return None

    def keep(self, declared: Any) -> None:
        """Hold a declared Zenoh object (subscriber, queryable…) for the life of the bus."""
        self._keep.append(declared)

    # ---------------------------------------------------------------- request / reply
    def serve(self, key: str, handler: Callable[[dict[str, str], bytes | None], messages.Message]) -> None:
        """Answer queries on absolute ``key`` with ``handler(parameters, payload) → Message``.

        A handler that raises is answered with an error ServiceReply; the query is always closed.
        """

        def on_query(query: zenoh.Query) -> None:
            with query:
                params = dict(query.parameters) if query.parameters is not None else {}
                payload = query.payload.to_bytes() if query.payload is not None else None
                try:
                    reply = handler(params, payload)
                except Exception as exc:
                    log.warning("service %s failed: %s", key, exc)
                    reply = messages.ServiceReply(0, time.time_ns(), "", False, f"{type(exc).__name__}: {exc}")
                try:
                    query.reply(key, messages.encode(reply))
                except Exception:
                    log.exception("could not reply on %s", key)

        self._keep.append(self.session.declare_queryable(key, on_query))

    def request(
        self,
        key_expr: str,
        cls: type[M],
        parameters: dict[str, str] | None = None,
        payload: bytes | None = None,
        timeout_s: float = 2.0,
        until_answered: bool = False,
    ) -> list[M]:
        """Query ``key_expr`` and return every valid reply of type ``cls`` (errors are logged).

        ``until_answered``: ask again (every 0.1 s) until someone answers or ``timeout_s`` is up.
        A tool that has just joined may not yet know the route to a far queryable (two routers
        away on another machine), and zenoh then answers a get at once with nothing.
        """
        end = time.monotonic() + timeout_s
        while True:
            out = self._request_once(key_expr, cls, parameters, payload, max(0.2, end - time.monotonic()))
            if out or not until_answered or time.monotonic() + 0.1 >= end:
                return out
            time.sleep(0.1)

    def _request_once(
        self, key_expr: str, cls: type[M], parameters: dict[str, str] | None, payload: bytes | None,
        timeout_s: float,
    ) -> list[M]:
        selector = zenoh.Selector(key_expr, parameters or {}) if parameters else key_expr
        out: list[M] = []
        kwargs: dict[str, Any] = {"timeout": timeout_s, "consolidation": zenoh.ConsolidationMode.NONE}
        if payload is not None:
            kwargs["payload"] = payload
        for reply in self.session.get(selector, **kwargs):
            if reply.ok is None:
                log.debug("error reply on %s: %r", key_expr, reply.err.payload.to_bytes())
                continue
            try:
                out.append(messages.decode(cls, reply.ok.payload.to_bytes()))
            except messages.MessageError as exc:
                log.warning("bad reply on %s: %s", key_expr, exc)
        return out

    # ---------------------------------------------------------------- liveliness
    def declare_token(self, key: str) -> None:
        """Hold a liveliness token on ``key`` for the life of the bus."""
        self._keep.append(self.session.liveliness().declare_token(key))

    def watch_liveliness(self, key_expr: str, callback: Callable[[str, bool], None]) -> None:
        """``callback(key, alive)`` on every token appearance/disappearance, existing ones included."""

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                callback(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
            except Exception:
                log.exception("liveliness callback failed")

        self._keep.append(self.session.liveliness().declare_subscriber(key_expr, on_sample, history=True))

    def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]:
        """Keys of the liveliness tokens alive now under ``key_expr``."""
        replies = self.session.liveliness().get(key_expr, timeout=timeout_s)
        return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)

    # ---------------------------------------------------------------- lifetime
    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if self._closed:
            return
        self._closed = True
        _OPEN.discard(self)
        self._keep.clear()
        try:
            self.session.close()
        except Exception as exc:  # a close timeout must not turn a clean exit into a crash
            log.warning("zenoh session close: %s", exc)

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: Every bus not closed yet. A session left open keeps the interpreter waiting for Zenoh's
#: callback threads at exit, for ever: :func:`close_all` is the last thing a command does.
_OPEN: weakref.WeakSet[Bus] = weakref.WeakSet()


def close_all() -> None:
    """Close every bus still open (a command that failed half-way must not hang at exit)."""
    for bus in list(_OPEN):
        bus.close()


def _open_session(config: BusConfig) -> zenoh.Session:
    """Open a session that also joins (or becomes) this host's rendezvous.

    Without a Zenoh config file, every session either listens on the rendezvous endpoint (the
    first one on the host) or connects to it, in addition to its own endpoints; so local tools
    such as ``retrace status`` always find the local processes. ``RETRACE_RENDEZVOUS=off``
    disables it (then only explicit endpoints are used). A session with ``hold_rendezvous`` off
    (command-line tools) only connects to it, and waits in the background for its holder.
    """
    rendezvous = config.rendezvous or os.environ.get("RETRACE_RENDEZVOUS", DEFAULT_RENDEZVOUS)
    if config.config_file or rendezvous in ("", "off"):
        return zenoh.open(build_zenoh_config(config))
    if not config.hold_rendezvous:
        return zenoh.open(build_zenoh_config(dataclasses.replace(config, connect=(*config.connect, rendezvous))))
    try:
        return zenoh.open(build_zenoh_config(
            dataclasses.replace(config, listen=(*config.listen, rendezvous))))
    except zenoh.ZError:
        # Someone holds the rendezvous: keep our own endpoints and meet the others through it.
        return zenoh.open(build_zenoh_config(
            dataclasses.replace(config, connect=(*config.connect, rendezvous))))


__all__ = ["DEFAULT_LEASE_MS", "DEFAULT_RENDEZVOUS", "Bus", "Counters", "Latest", "Publisher", "close_all"]
