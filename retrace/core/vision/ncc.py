"""Horizontal normalised cross-correlation sweep (docs/visual-planner.md §5.1–§5.2, §5.4).

The reference (teach) image is padded with D zero columns on each side and the query slides
over it; offset k − D of window k. A positive offset means the query's content sits further
LEFT than in the reference (``np.roll(T, -5, axis=1)`` → +5), which calls for a CCW correction.

Exact Pearson NCC, computed fast. The numerators of every offset are one circular
cross-correlation of length L ≥ W + D (wrapped products land in the zero padding): the rows'
DFTs, the rows summed in the frequency domain as one batched matrix-vector product, and one
inverse DFT per keyframe (the reference is stored shifted so that the windows are one reversed
slice of it). The reference-window energies Σ(R_k − mean R_k)² do not depend on the query, so
they are computed once per keyframe with the reference spectra. At this size a call's fixed
cost outweighs its arithmetic, so a frame (:func:`match_window`) is a dozen numpy/OpenCV calls:
the query's mean needs no pass of its own (see :func:`prepare_reference`), nothing is copied
that a strided view can serve, and no object is built per frame.
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

#: Energies below this are a flat (zero-variance) window or query: correlation 0, never NaN.
FLAT_ENERGY = 1e-9
#: Correlations this close to the best count as a tie, which goes to the most negative offset
#: (docs/visual-planner.md §5.1); rounding would otherwise pick between equal windows at random.
TIE_TOLERANCE = 1e-12
_FORWARD_ROWS = cv2.DFT_ROWS | cv2.DFT_COMPLEX_OUTPUT
_INVERSE_ROWS = cv2.DFT_INVERSE | cv2.DFT_ROWS | cv2.DFT_REAL_OUTPUT | cv2.DFT_SCALE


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
    """Teach images ready for matching: row spectra of the shifted images and window energies.

    ``spectra`` is (F, K, H) complex (frequency-major, so a window of keyframes is a view),
    ``energies`` (K, 2D+1): Σ over window k of (R_k − mean R_k)². K may be 1 or a whole route.
    ``textured`` (K,) is 1 where some window has variance, 0 for a flat image (offset 0).
    """

    spectra: np.ndarray
    energies: np.ndarray
    inverse_norms: np.ndarray  # 1/√energy, 0 where the window has no variance
    textured: np.ndarray
    width: int
    height: int
    search_range_px: int
    fft_length: int

    def __len__(self) -> int:
        return int(self.spectra.shape[1])

    def window(self, start: int, stop: int) -> PreparedReference:
        """Keyframes start … stop−1 (a view, no copy)."""
        return PreparedReference(self.spectra[:, start:stop], self.energies[start:stop],
                                 self.inverse_norms[start:stop], self.textured[start:stop],
                                 self.width, self.height, self.search_range_px, self.fft_length)

    def subset(self, indices: np.ndarray | list[int]) -> PreparedReference:
        """The same bank restricted to ``indices`` (in that order); a view for a contiguous range."""
        idx = np.asarray(indices, dtype=np.intp)
        if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
            return self.window(int(idx[0]), int(idx[0]) + len(idx))
        return dataclasses.replace(self, spectra=self.spectra[:, idx], energies=self.energies[idx],
                                   inverse_norms=self.inverse_norms[idx], textured=self.textured[idx])


@dataclasses.dataclass(frozen=True)
class PreparedQuery:
    """A query image ready for matching: its row DFT as an (F, H, 1) view and its energy Σ(Q − mean Q)²."""

    spectrum: np.ndarray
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
    """One (H, W) or a stack (K, H, W) of normalised teach images → a :class:`PreparedReference`.

    Image k is stored as the conjugate row spectra of B_k − mean(B_k), where B_k (H × L) holds
    column c of the image at column (c − D) mod L. For a query Q padded to L columns with its own
    mean m, the circular correlation Σ_i (B_k[i] − b̄) Q_pad[i + j] at lag j = 2D − n is the
    numerator Σ R_k,n (Q − m) of window n: Q_pad = (Q − m, 0 …) + m, and the constants cancel
    because Σ (B_k − b̄) = 0 and Σ (Q − m) = 0.
    """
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
    energies[energies < FLAT_ENERGY] = 0.0
    fft_length = _fast_length(width + d)
    shifted = np.zeros((k, height, fft_length))
    shifted[:, :, (np.arange(width) - d) % fft_length] = stack
    shifted -= shifted.mean(axis=(1, 2), keepdims=True)
    spectra = np.conj(np.fft.rfft(shifted, axis=2)).transpose(2, 0, 1)
    inverse_norms = np.zeros_like(energies)
    np.divide(1.0, np.sqrt(energies), out=inverse_norms, where=energies > 0.0)
    textured = np.any(energies > 0.0, axis=1).astype(np.int64)
    return PreparedReference(np.ascontiguousarray(spectra), energies, inverse_norms, textured,
                             width, height, d, fft_length)


def _query_spectrum(image: np.ndarray, reference: PreparedReference) -> tuple[np.ndarray, float]:
    """The query's row DFT as an (F, H, 1) view and its energy Σ(Q − mean Q)² (0 if flat).

    The query is padded to L columns with its own mean (see :func:`prepare_reference`).
    """
    q = np.asarray(image, dtype=np.float64)
    if q.shape != (reference.height, reference.width):
        raise ValueError(
            f"query is {q.shape[1]}x{q.shape[0]}, references are {reference.width}x{reference.height}"
        )
    mean, std = cv2.meanStdDev(q)
    energy = float(std[0, 0]) ** 2 * q.size
    length = reference.fft_length
    padded = cv2.copyMakeBorder(q, 0, 0, 0, length - reference.width, cv2.BORDER_CONSTANT, value=mean[0, 0])
    spectrum = cv2.dft(padded, flags=_FORWARD_ROWS).view(np.complex128)[:, : length // 2 + 1]
    return spectrum.transpose(1, 0, 2), (energy if energy >= FLAT_ENERGY else 0.0)


def _scaled_numerators(spectra: np.ndarray, inverse_norms: np.ndarray, search_range_px: int, fft_length: int,
                       query_spectrum: np.ndarray) -> np.ndarray:
    """(K, 2D+1): each window's numerator over its norm, Σ(R_k − mean)(Q − mean) / ‖R_k − mean‖."""
    cross = np.zeros((spectra.shape[1], fft_length, 2))  # upper half unread: the inverse DFT is real
    np.matmul(spectra, query_spectrum,  # Σ_h conj(R̂)·Q̂
              out=cross.view(np.complex128)[:, : spectra.shape[0]].transpose(1, 0, 2))
    return cv2.dft(cross, flags=_INVERSE_ROWS)[:, 2 * search_range_px::-1] * inverse_norms


def _best(spectra: np.ndarray, inverse_norms: np.ndarray, textured: np.ndarray, search_range_px: int,
          fft_length: int, query_spectrum: np.ndarray, energy: float) -> tuple[np.ndarray, np.ndarray]:
    """(offsets_px, correlations) of the best window of each keyframe; ties → the lowest offset.

    The best window is found before the query's norm (a positive factor) is divided out, and
    only the K winners are scaled. A flat keyframe gives offset 0 (as :func:`match_many`).
    """
    if energy <= 0.0:
        return np.zeros(len(textured), np.int64), np.zeros(len(textured))
    scaled = _scaled_numerators(spectra, inverse_norms, search_range_px, fft_length, query_spectrum)
    query_norm = math.sqrt(energy)
    corr = scaled.max(axis=1)
    best = (scaled >= (corr - TIE_TOLERANCE * query_norm)[:, None]).argmax(axis=1)
    corr *= 1.0 / query_norm
    np.minimum(corr, 1.0, out=corr)  # rounding; np.clip costs more per call
    return (best - search_range_px) * textured, np.maximum(corr, -1.0, out=corr)


def match_window(reference: PreparedReference, image: np.ndarray, start: int, stop: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The per-frame path: (offsets_px, correlations) of a normalised (H, W) query against
    keyframes start … stop−1, as :func:`best_offsets` on ``reference.window(start, stop)``."""
    query_spectrum, energy = _query_spectrum(image, reference)
    return _best(reference.spectra[:, start:stop], reference.inverse_norms[start:stop],
                 reference.textured[start:stop], reference.search_range_px, reference.fft_length,
                 query_spectrum, energy)


def prepare_query(image: np.ndarray, reference: PreparedReference) -> PreparedQuery:
    """A normalised (H, W) query image → :class:`PreparedQuery` for matching against ``reference``."""
    spectrum, energy = _query_spectrum(image, reference)
    return PreparedQuery(spectrum, energy, reference.width, reference.height, reference.fft_length)


def _check_geometry(reference: PreparedReference, query: PreparedQuery) -> None:
    if query.fft_length != reference.fft_length or query.width != reference.width:
        raise ValueError("query was prepared for a different reference geometry")


def correlation_curves(reference: PreparedReference, query: PreparedQuery) -> np.ndarray:
    """(K, 2D+1) exact Pearson NCC of the query against each reference at every offset."""
    _check_geometry(reference, query)
    curves = _scaled_numerators(reference.spectra, reference.inverse_norms, reference.search_range_px,
                                reference.fft_length, query.spectrum)
    if query.energy <= 0.0:
        return np.zeros_like(curves)
    curves *= 1.0 / math.sqrt(query.energy)
    return np.clip(curves, -1.0, 1.0, out=curves)


def match_many(reference: PreparedReference, query: PreparedQuery) -> list[MatchResult]:
    """Match the query against every image of ``reference``; one :class:`MatchResult` each."""
    curves = correlation_curves(reference, query)
    peaks = curves.max(axis=1)
    best = np.argmax(curves >= (peaks - TIE_TOLERANCE)[:, None], axis=1)
    out = []
    d = reference.search_range_px
    for i, curve in enumerate(curves):
        if query.energy == 0.0 or not reference.textured[i]:
            out.append(MatchResult(0, 0.0, curve, True))
        else:
            out.append(MatchResult(int(best[i]) - d, float(peaks[i]), curve, False))
    return out


def best_offsets(reference: PreparedReference, query: PreparedQuery) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised (offsets_px, correlations) of the query against every reference image."""
    _check_geometry(reference, query)
    return _best(reference.spectra, reference.inverse_norms, reference.textured, reference.search_range_px,
                 reference.fft_length, query.spectrum, query.energy)


def match(reference_image: np.ndarray, query_image: np.ndarray, search_range_px: int = 75) -> MatchResult:
    """NCC sweep of one normalised query against one normalised reference, offsets ±D."""
    ref = prepare_reference(reference_image, search_range_px)
    return match_many(ref, prepare_query(query_image, ref))[0]


def offset_to_rad(offset_px: float, fov_deg: float = 75.0, width_px: int = 115) -> float:
    """Image offset → heading angle, equal angle per column (docs/visual-planner.md §6): δ = px·FOV/W."""
    return offset_px * math.radians(fov_deg) / width_px
