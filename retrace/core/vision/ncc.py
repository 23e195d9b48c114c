"""Horizontal normalised cross-correlation sweep (docs/visual-planner.md §5.1–§5.2, §5.4).

The reference (teach) image is padded with D zero columns on each side and the query slides
over it; offset k − D of window k. A positive offset means the query's content sits further
LEFT than in the reference (``np.roll(T, -5, axis=1)`` → +5), which calls for a CCW correction.

Exact Pearson NCC, computed fast: the numerator of every offset at once is one FFT
cross-correlation (rows summed in the frequency domain, as one batched matrix-vector product
over frequencies), and the reference-window energies Σ(R_k − mean R_k)² do not depend on the
query, so they are computed once per keyframe. The FFT length only needs W + D (not W + 2D):
wrapped products land in the zero padding.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.fft


def _fast_length(n: int) -> int:
    """Smallest 2·3·5-smooth integer ≥ n (fast FFT sizes)."""
    best = 1 << max(0, (n - 1).bit_length())
    p5 = 1
    while p5 < 2 * n:
        p35 = p5
        while p35 < 2 * n:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


@dataclasses.dataclass(frozen=True)
class PreparedReference:
    """Teach images ready for matching: row FFTs of the padded images and window energies.

    ``spectra`` is (F, K, H) complex (frequency-major, so a window of keyframes is a view),
    ``energies`` (K, 2D+1): Σ over window k of (R_k − mean R_k)². K may be 1 or a whole route.
    """

    spectra: np.ndarray
    energies: np.ndarray
    inverse_norms: np.ndarray  # 1/√energy, 0 where the window has no variance
    width: int
    height: int
    search_range_px: int
    fft_length: int

    def __len__(self) -> int:
        return int(self.spectra.shape[1])

    def window(self, start: int, stop: int) -> PreparedReference:
        """Keyframes start … stop−1 (a view, no copy)."""
        return dataclasses.replace(self, spectra=self.spectra[:, start:stop], energies=self.energies[start:stop],
                                   inverse_norms=self.inverse_norms[start:stop])

    def subset(self, indices: np.ndarray | list[int]) -> PreparedReference:
        """The same bank restricted to ``indices`` (in that order); a view for a contiguous range."""
        idx = np.asarray(indices, dtype=np.intp)
        if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
            return self.window(int(idx[0]), int(idx[0]) + len(idx))
        return dataclasses.replace(self, spectra=self.spectra[:, idx], energies=self.energies[idx],
                                   inverse_norms=self.inverse_norms[idx])


@dataclasses.dataclass(frozen=True)
class PreparedQuery:
    """A query image ready for matching: conjugated row FFT (F, H, 1) of the zero-mean image, its energy."""

    spectrum_conj: np.ndarray
    energy: float
    width: int
    height: int
    fft_length: int


@dataclasses.dataclass(frozen=True)
class MatchResult:
    """Best offset (px), its correlation, the whole curve (offsets −D … +D) and a degenerate flag.

    ``degenerate`` is True when the query or every window has zero variance: then the curve is
    all zero, offset 0, correlation 0 (docs/visual-planner.md §11 item 2: never NaN).
    """

    offset_px: int
    correlation: float
    curve: np.ndarray
    degenerate: bool = False


def prepare_reference(images: np.ndarray, search_range_px: int = 75) -> PreparedReference:
    """One (H, W) or a stack (K, H, W) of normalised teach images → a :class:`PreparedReference`."""
    stack = np.asarray(images, dtype=np.float64)
    if stack.ndim == 2:
        stack = stack[None]
    if stack.ndim != 3:
        raise ValueError(f"expected (H, W) or (K, H, W) images, got shape {stack.shape}")
    if search_range_px < 0:
        raise ValueError(f"search range must be ≥ 0, got {search_range_px}")
    k, height, width = stack.shape
    d = int(search_range_px)
    padded_width = width + 2 * d
    n = height * width
    padded = np.zeros((k, height, padded_width), dtype=np.float64)
    padded[:, :, d:d + width] = stack
    # Window sums of R and R² over columns k … k+W−1, from column cumulative sums.
    col1 = np.concatenate([np.zeros((k, 1)), np.cumsum(padded.sum(axis=1), axis=1)], axis=1)
    col2 = np.concatenate([np.zeros((k, 1)), np.cumsum((padded * padded).sum(axis=1), axis=1)], axis=1)
    s1 = col1[:, width:] - col1[:, :-width]
    s2 = col2[:, width:] - col2[:, :-width]
    energies = np.maximum(s2 - s1 * s1 / n, 0.0)
    energies[energies < 1e-9] = 0.0
    fft_length = _fast_length(width + d)
    buffer = np.zeros((k, height, fft_length))
    buffer[:, :, d:d + width] = stack  # the padded image, its right padding wrapped onto the left
    spectra = np.ascontiguousarray(scipy.fft.rfft(buffer, axis=2).transpose(2, 0, 1))
    inverse_norms = np.zeros_like(energies)
    np.divide(1.0, np.sqrt(energies), out=inverse_norms, where=energies > 0.0)
    return PreparedReference(spectra, energies, inverse_norms, width, height, d, fft_length)


def prepare_query(image: np.ndarray, reference: PreparedReference) -> PreparedQuery:
    """A normalised (H, W) query image → :class:`PreparedQuery` for matching against ``reference``."""
    q = np.asarray(image, dtype=np.float64)
    if q.shape != (reference.height, reference.width):
        raise ValueError(
            f"query is {q.shape[1]}x{q.shape[0]}, references are {reference.width}x{reference.height}"
        )
    q0 = q - q.mean()
    energy = float(np.sum(q0 * q0))
    spectrum = scipy.fft.rfft(q0.T, n=reference.fft_length, axis=0)  # (F, H)
    np.conjugate(spectrum, out=spectrum)
    return PreparedQuery(spectrum[:, :, None], energy, reference.width, reference.height, reference.fft_length)


def correlation_curves(reference: PreparedReference, query: PreparedQuery) -> np.ndarray:
    """(K, 2D+1) exact Pearson NCC of the query against each reference at every offset."""
    if query.fft_length != reference.fft_length or query.width != reference.width:
        raise ValueError("query was prepared for a different reference geometry")
    cross = np.matmul(reference.spectra, query.spectrum_conj)[:, :, 0]  # (F, K): Σ_h R̂·conj(Q̂)
    numerators = scipy.fft.irfft(cross, n=reference.fft_length, axis=0)[: 2 * reference.search_range_px + 1].T
    if query.energy <= 0.0:
        return np.zeros_like(numerators)
    curves = numerators * reference.inverse_norms
    curves *= 1.0 / math.sqrt(query.energy)
    return np.clip(curves, -1.0, 1.0, out=curves)


def match_many(reference: PreparedReference, query: PreparedQuery) -> list[MatchResult]:
    """Match the query against every image of ``reference``; one :class:`MatchResult` each."""
    curves = correlation_curves(reference, query)
    best = np.argmax(curves, axis=1)  # ties → the first (most negative) offset, as the reference
    out = []
    d = reference.search_range_px
    for i, curve in enumerate(curves):
        degenerate = query.energy == 0.0 or not np.any(reference.energies[i] > 0.0)
        if degenerate:
            out.append(MatchResult(0, 0.0, curve, True))
        else:
            out.append(MatchResult(int(best[i]) - d, float(curve[best[i]]), curve, False))
    return out


def best_offsets(reference: PreparedReference, query: PreparedQuery) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised (offsets_px, correlations) of the query against every reference image."""
    curves = correlation_curves(reference, query)
    best = np.argmax(curves, axis=1)
    corr = curves[np.arange(len(best)), best]
    offsets = best - reference.search_range_px
    if query.energy == 0.0:
        offsets = np.zeros_like(offsets)
    offsets[corr == 0.0] = 0
    return offsets.astype(np.int64), corr


def match(reference_image: np.ndarray, query_image: np.ndarray, search_range_px: int = 75) -> MatchResult:
    """NCC sweep of one normalised query against one normalised reference, offsets ±D."""
    ref = prepare_reference(reference_image, search_range_px)
    return match_many(ref, prepare_query(query_image, ref))[0]


def offset_to_rad(offset_px: float, fov_deg: float = 75.0, width_px: int = 115) -> float:
    """Image offset → heading angle, equal angle per column (docs/visual-planner.md §6): δ = px·FOV/W."""
    return offset_px * math.radians(fov_deg) / width_px
