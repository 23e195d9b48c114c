"""Dall'Osto et al.'s continuous corrections (reference/visual-planner.md §7.5), as pure functions.

Orientation: Δθ = (1 − u)·δ_{n−1} + u·δ_n, rc = K_θ·Δθ (CCW positive; a positive image offset
means the robot is yawed clockwise or displaced right of the path, so it steers left).
Along-path: centroid of the thresholded, normalised correlations over teach images
n−SR'−1 … n+SR' with weights (j − n) + 0.5, minus odometry's (u − 0.5); d_c = −K_p·pos·Δg.
"""

from __future__ import annotations

from collections.abc import Mapping


def heading_correction(
    delta_prev_rad: float, delta_next_rad: float, rho_prev: float, rho_next: float, u: float,
    gain: float, threshold: float, turning: bool,
) -> float:
    """rc (rad, CCW positive) for one frame; 0 on turns, unrecognised images or u outside [0, 1]."""
    if turning or max(rho_prev, rho_next) < threshold or u < 0.0 or u > 1.0:
        return 0.0
    return gain * ((1.0 - u) * delta_prev_rad + u * delta_next_rad)


def reduced_search_range(n: int, count: int, search_range: int) -> int:
    """SR' = min(SR, n − 1, N − n − 1): symmetric window inside the route (reference §11 item 10)."""
    return max(0, min(search_range, n - 1, count - n - 1))


def along_path_position(
    n: int, count: int, search_range: int, correlations: Mapping[int, float], u: float, threshold: float
) -> float | None:
    """pos (in goal spacings, > 0: further along than odometry believes), or None if nothing matched.

    Uses teach indices n−SR'−1 … n+SR' (2·SR'+2 of them; n+SR'+1 is not used), weights
    (j − n) + 0.5; skipped when Σρ̂ = 0 (reference §11 item 9).
    """
    sr = reduced_search_range(n, count, search_range)
    weights, rhos = [], []
    for j in range(n - sr - 1, n + sr + 1):
        if j < 0 or j >= count or j not in correlations:
            continue
        weights.append((j - n) + 0.5)
        rhos.append(max(correlations[j] - threshold, 0.0))
    total = sum(rhos)
    if total <= 0.0:
        return None
    centroid = sum(w * r for w, r in zip(weights, rhos, strict=True)) / total
    return centroid - (u - 0.5)


def along_path_correction(pos: float | None, spacing_m: float, gain: float) -> float:
    """d_c (m): < 0 pulls the goal nearer (the robot is further along than odometry says)."""
    if pos is None:
        return 0.0
    return -gain * pos * spacing_m
