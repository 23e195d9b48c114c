"""A route's keyframe images preprocessed and prepared for matching (once, at repeat start)."""

from __future__ import annotations

import numpy as np

from retrace.core.planner_config import PlannerConfig
from retrace.core.vision.ncc import PreparedReference, prepare_reference
from retrace.core.vision.preprocess import preprocess
from retrace.route.format import Route, RouteError


def normalise_frame(image: np.ndarray, config: PlannerConfig) -> np.ndarray:
    """A camera frame → the planner's patch-normalised W × H image (route image parameters)."""
    return preprocess(image, config.image.width_px, config.image.height_px, config.image.patch_size_px,
                      config.image.crop_top, config.image.crop_bottom)


def prepare_banks(images: np.ndarray, config: PlannerConfig) -> tuple[PreparedReference, PreparedReference | None]:
    """The prepared bank of normalised keyframe images (K × H × W), and its near band (the bottom
    ``near_band.rows`` rows, matched on their own) or None when that is off."""
    rows = config.near_band.rows
    near = prepare_reference(images[:, -rows:], config.image.search_range_px) if rows else None
    return prepare_reference(images, config.image.search_range_px), near


def prepare_route(route: Route, config: PlannerConfig
                  ) -> tuple[np.ndarray, PreparedReference, PreparedReference | None]:
    """(N × 3 poses, prepared bank, near band or None) of a route; image parameters must be the route's."""
    if len(route.keyframes) < 2:
        raise RouteError(f"{route.path}: {len(route.keyframes)} keyframe(s); a route needs at least 2")
    if config.image_keys() != route.config.image_keys():
        raise RouteError(f"{route.path}: taught with image parameters {route.config.image_keys()}, "
                         f"repeat asked for {config.image_keys()}")
    if not 0 <= config.near_band.rows < config.image.height_px:
        raise RouteError(f"near_band_rows {config.near_band.rows} must be below the image's "
                         f"{config.image.height_px} rows")
    images = np.stack([normalise_frame(image, config) for image in route.images()])
    return (route.poses, *prepare_banks(images, config))
