"""Taught routes on disk: a self-describing folder written crash-safely, read with validation."""

from retrace.route.format import (
    FORMAT_NAME,
    FORMAT_VERSION,
    Keyframe,
    Route,
    RouteError,
    RouteWriter,
    load_route,
)

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "Keyframe", "Route", "RouteError", "RouteWriter", "load_route"]
