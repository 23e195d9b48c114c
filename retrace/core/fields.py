"""One dataclass from the same-named fields of another: the shapes a thing takes across layers
(the localiser's reference sample, the Reference message, the controller's tracking reference)
are copied by field name, never by position."""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

T = TypeVar("T")


def by_name(cls: type[T], source: object, **given: Any) -> T:
    """A ``cls`` whose fields are ``given`` or else ``source``'s attributes of the same name (a
    field ``source`` lacks keeps its default; one without a default is an error)."""
    values = dict(given)
    for field in dataclasses.fields(cls):  # type: ignore[arg-type]
        if field.init and field.name not in values and hasattr(source, field.name):
            values[field.name] = getattr(source, field.name)
    return cls(**values)
