"""Repeat-mode localisation: taught path geometry, Dall'Osto corrections, reference sampling."""

from retrace.core.localisation.localiser import (
    FINISHED,
    IDLE,
    LOST,
    REPEATING,
    CorrectionResult,
    RepeatLocaliser,
    StateChange,
)
from retrace.core.localisation.path import PathSample, TaughtPath
from retrace.core.localisation.reference import ReferenceSample, ReferenceState, advance_reference

__all__ = [
    "FINISHED", "IDLE", "LOST", "REPEATING", "CorrectionResult", "PathSample", "ReferenceSample",
    "ReferenceState", "RepeatLocaliser", "StateChange", "TaughtPath", "advance_reference",
]
