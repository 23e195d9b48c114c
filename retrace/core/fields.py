"""One dataclass from the same-named fields of another: the shapes a thing takes across layers
(the localiser's reference sample, the Reference message, the controller's tracking reference)
are copied by field name, never by position."""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, TypeVar

T = TypeVar("T")


def by_name(cls: type[T], source: object, **given: Any) -> T:
    """A ``cls`` whose fields are ``given`` or else ``source``'s attributes of the same name (a
    field ``source`` lacks keeps its default; one without a default is an error)."""
    values = dict(given)
    for name in _init_fields(cls):
        if name not in values and hasattr(source, name):
            values[name] = getattr(source, name)
    return cls(**values)


@functools.cache
def _init_fields(cls: type) -> tuple[str, ...]:
    """The names of ``cls``'s init fields (looked up once per class: a reference is copied 50 times a second)."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.init)
