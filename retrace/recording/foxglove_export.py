"""``retrace export --foxglove``: a recording rewritten in schemas Foxglove decodes.

Foxglove does not decode msgpack (docs/zenoh-mcap.md §6.1), so each message goes through the same
translation as the live viewer (:mod:`retrace.foxglove.bridge`): images, transforms, poses,
trails, the taught route, the planner's belief, log lines, and every message as typed JSON.
Log time and publish time are each message's stamp: one clock, sim time in a simulation.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from retrace import messages
from retrace.recording import schemas
from retrace.recording.reader import RecordingReader
from retrace.recording.replay import relative_key
from retrace.route.format import Route, RouteError, load_route


@dataclasses.dataclass(frozen=True)
class ExportReport:
    """How many messages went out per exported channel, and what was skipped."""

    output: Path
    channels: dict[str, int]
    skipped: dict[str, int]
    problems: tuple[str, ...]
    route: Path | None = None


def route_finder(recording: Path) -> Callable[[str], Route | None]:
    """Finds the route a planner named (``PlannerState.route``): as named, else next to the recording."""

    def find(where: str) -> Route | None:
        for candidate in (Path(where), recording.parent / Path(where).name):
            try:
                return load_route(candidate)
            except RouteError:
                continue
        return None

    return find


def export_foxglove(source: str | Path, output: str | Path, *, overwrite: bool = False,
                    route: Route | None = None, thumbnails: bool = True) -> ExportReport:
    """Write ``output``: every decodable message of ``source`` in Foxglove schemas.

    ``route`` is drawn if given; otherwise the route the planner announced, if it can be found.
    """
    import foxglove

    from retrace.foxglove.bridge import FoxgloveBridge

    source, output = Path(source), Path(output)
    reader = RecordingReader(source)
    context = foxglove.Context()
    writer = foxglove.open_mcap(str(output), allow_overwrite=overwrite, context=context)
    bridge = FoxgloveBridge(context, route, thumbnails=thumbnails, find_route=route_finder(source))
    skipped: dict[str, int] = {}
    try:
        for m in reader.messages():
            cls = schemas.message_class(m.channel.schema_name) or messages.MESSAGE_TYPES.get(
                messages.peek_type(m.data) or "")
            if cls is None or m.channel.message_encoding != schemas.MESSAGE_ENCODING:
                skipped[m.topic] = skipped.get(m.topic, 0) + 1
                continue
            try:
                msg = messages.decode(cls, m.data)
            except messages.MessageError:
                skipped[m.topic] = skipped.get(m.topic, 0) + 1
                continue
            bridge.add(relative_key(m.topic), msg)
    finally:
        writer.close()
    drawn = bridge.route.path if bridge.route is not None else None
    return ExportReport(output, dict(bridge.counts), skipped, tuple(str(p) for p in reader.problems), drawn)
