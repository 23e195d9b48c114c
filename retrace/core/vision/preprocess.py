"""Image preprocessing of the visual planner (docs/visual-planner.md §4).

Greyscale (OpenCV BGR weights), optional removal of rows (to keep a forward-looking band),
INTER_AREA resize to W × H, and 9 × 9 patch normalisation over truncated border windows with
population standard deviation, 0/0 → 0 and clipping to [−1, 1].
"""

from __future__ import annotations

import functools

import cv2
import numpy as np


def to_grey(image: np.ndarray) -> np.ndarray:
    """H×W (grey), H×W×3 (BGR) or H×W×4 (BGRA) → H×W grey, same dtype (cv2 BGR→grey weights)."""
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 1:
        return image[:, :, 0]
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    raise ValueError(f"expected a grey, BGR or BGRA image, got shape {image.shape}")


def crop_rows(image: np.ndarray, top_fraction: float, bottom_fraction: float) -> np.ndarray:
    """Drop the top and bottom fractions of the rows (e.g. ceiling and fisheye rim)."""
    if not (0.0 <= top_fraction < 1.0 and 0.0 <= bottom_fraction < 1.0
            and top_fraction + bottom_fraction < 1.0):
        raise ValueError(f"crop fractions top={top_fraction} bottom={bottom_fraction} leave no rows")
    rows = image.shape[0]
    top = round(rows * top_fraction)
    bottom = rows - round(rows * bottom_fraction)
    if bottom - top < 1:
        raise ValueError(f"crop of {rows} rows by {top_fraction}/{bottom_fraction} leaves no rows")
    return image[top:bottom]


def area_resize(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """OpenCV INTER_AREA resize to width × height (area averaging when downscaling); dtype kept."""
    if image.shape[1] == width and image.shape[0] == height:
        return image
    return cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)


def _window_sums(values: np.ndarray, patch_size: int) -> tuple[np.ndarray, np.ndarray]:
    """Sums of values and of their squares over each truncated patch_size² window (zeros outside).

    OpenCV's box filters accumulate in double, so for integer-valued input the sums are exact.
    """
    size = (patch_size, patch_size)
    s1 = cv2.boxFilter(values, cv2.CV_64F, size, normalize=False, borderType=cv2.BORDER_CONSTANT)
    s2 = cv2.sqrBoxFilter(values, cv2.CV_64F, size, normalize=False, borderType=cv2.BORDER_CONSTANT)
    return s1, s2


@functools.lru_cache(maxsize=16)
def _window_counts(rows: int, cols: int, half: int) -> np.ndarray:
    """Number of in-image pixels in each truncated window (read-only, cached per shape)."""
    row_n = np.minimum(np.arange(rows) + half + 1, rows) - np.maximum(np.arange(rows) - half, 0)
    col_n = np.minimum(np.arange(cols) + half + 1, cols) - np.maximum(np.arange(cols) - half, 0)
    counts = np.outer(row_n, col_n).astype(np.float64)
    counts.setflags(write=False)
    return counts


def patch_normalise(image: np.ndarray, patch_size: int = 9) -> np.ndarray:
    """Local (I − μ)/σ over truncated patch_size² windows, population σ, 0/0 → 0, clip [−1, 1].

    Window sums come from box filters with zero borders, exact for integer-valued input (uint8
    frames), so the result equals a brute-force loop to rounding (docs/visual-planner.md §4 step 3).
    """
    if patch_size < 1 or patch_size % 2 == 0:
        raise ValueError(f"patch size must be odd and positive, got {patch_size}")
    if image.ndim != 2:
        raise ValueError(f"patch normalisation needs a 2-D image, got shape {image.shape}")
    values = np.ascontiguousarray(image, dtype=np.float64)
    n = _window_counts(*values.shape, patch_size // 2)
    s1, s2 = _window_sums(values, patch_size)
    mean = s1 / n
    var = np.maximum((n * s2 - s1 * s1) / (n * n), 0.0)
    # Float input can leave rounding residue in a constant window: treat it as zero variance.
    var[var <= 1e-12 * np.maximum(1.0, s2 / n)] = 0.0
    sigma = np.sqrt(var)
    out = np.zeros_like(values)
    np.divide(values - mean, sigma, out=out, where=sigma > 0.0)
    return np.clip(out, -1.0, 1.0, out=out)


def preprocess(
    image: np.ndarray,
    width: int = 115,
    height: int = 44,
    patch_size: int = 9,
    crop_top: float = 0.0,
    crop_bottom: float = 0.0,
) -> np.ndarray:
    """Camera frame (grey or BGR) → H × W float64 patch-normalised image in [−1, 1]."""
    grey = to_grey(image)
    if crop_top or crop_bottom:
        grey = crop_rows(grey, crop_top, crop_bottom)
    return patch_normalise(area_resize(grey, width, height), patch_size)
