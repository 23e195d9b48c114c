"""Image core of the visual planner: greyscale, area resize, patch normalisation, NCC sweep.

Follows Dall'Osto, Fischer & Milford (IROS 2021) as specified in docs/visual-planner.md
§4–§6; pure functions on numpy arrays, no I/O.
"""

from retrace.core.vision.ncc import (
    MatchResult,
    PreparedReference,
    match,
    match_many,
    match_window,
    offset_to_rad,
    prepare_query,
    prepare_reference,
)
from retrace.core.vision.preprocess import area_resize, crop_rows, patch_normalise, preprocess, to_grey

__all__ = [
    "MatchResult", "PreparedReference", "area_resize", "crop_rows", "match", "match_many", "match_window",
    "offset_to_rad", "patch_normalise", "prepare_query", "prepare_reference", "preprocess", "to_grey",
]
