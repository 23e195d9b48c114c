"""Straightforward, slow reference implementations used to check the fast image core.

Brute-force patch normalisation over truncated windows and a per-offset Pearson NCC loop
(numpy/scipy), written directly from docs/visual-planner.md §4 and §5.2.
"""

from __future__ import annotations

import numpy as np
from scipy import stats


def patch_normalise_loop(image: np.ndarray, patch: int = 9) -> np.ndarray:
    """Pixel-by-pixel truncated-window normalisation with population σ, 0/0 → 0, clip."""
    img = image.astype(np.float64)
    rows, cols = img.shape
    half = patch // 2
    out = np.zeros_like(img)
    for y in range(rows):
        for x in range(cols):
            w = img[max(0, y - half):y + half + 1, max(0, x - half):x + half + 1]
            sigma = w.std()
            out[y, x] = 0.0 if sigma == 0 else (img[y, x] - w.mean()) / sigma
    return np.clip(out, -1.0, 1.0)


def ncc_sweep_reference(reference: np.ndarray, query: np.ndarray, d: int) -> np.ndarray:
    """Pearson NCC of the query against each window of the zero-padded reference (offsets −d … +d)."""
    rows, cols = reference.shape
    padded = np.zeros((rows, cols + 2 * d))
    padded[:, d:d + cols] = reference
    curve = np.zeros(2 * d + 1)
    q = query.ravel()
    for k in range(2 * d + 1):
        window = padded[:, k:k + cols].ravel()
        if window.std() == 0 or q.std() == 0:
            continue
        curve[k] = stats.pearsonr(window, q).statistic
    return curve


def match_reference(reference: np.ndarray, query: np.ndarray, d: int) -> tuple[int, float]:
    """(offset, correlation) by the slow loop."""
    curve = ncc_sweep_reference(reference, query, d)
    k = int(np.argmax(curve))
    return k - d, float(curve[k])
