"""Shapes copied by field name (core/fields.by_name), never by position."""

from __future__ import annotations

import dataclasses

import pytest

from retrace import messages
from retrace.core.control.errors import TrackingReference
from retrace.core.fields import by_name
from retrace.core.localisation import ReferenceSample


def test_a_reference_crosses_the_layers_field_by_field() -> None:
    sample = ReferenceSample(1.0, 2.0, 0.5, 0.3, 0.1, 0.2, -0.4, 7, 0.25, stop=True)
    message = by_name(messages.Reference, sample, seq=3, stamp_ns=10, frame_id="odom")
    assert (message.seq, message.stamp_ns, message.frame_id) == (3, 10, "odom")
    shared = {f.name for f in dataclasses.fields(ReferenceSample)}
    assert {n: getattr(message, n) for n in shared} == dataclasses.asdict(sample)
    tracking = by_name(TrackingReference, message)
    assert dataclasses.asdict(tracking) == {f.name: getattr(sample, f.name) for f in dataclasses.fields(tracking)}


def test_a_missing_field_without_a_default_is_an_error() -> None:
    with pytest.raises(TypeError):
        by_name(messages.Reference, object(), seq=1, stamp_ns=1, frame_id="")
