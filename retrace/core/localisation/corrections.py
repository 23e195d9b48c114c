"""Dall'Osto et al.'s continuous corrections (docs/visual-planner.md §7.5), as pure functions.

Orientation: Δθ = (1 − u)·δ_{n−1} + u·δ_n, rc = K_θ·Δθ (CCW positive; a positive image offset
means the robot is yawed clockwise or displaced right of the path, so it steers left).
Innovation (retrace, not in the public code): the offsets are compared with what odometry
predicts. With the robot believed yawed by ψ_j = θ − θ_j from keyframe j, a correct odometry
predicts δ_j = −ψ_j, so δ_j + ψ_j is the part odometry did not explain (its heading error plus
the parallax of a lateral offset). The public code uses δ_j itself, which also counts the
controller's own transients (a start 10° off, a swing out of a turn) as odometry error. An
innovation more than ``heading_gate_deg`` from the median of the last frames' is a false NCC peak
(passers-by, lighting) and is skipped; a real error, a start 10° off, is seen by every frame.
Measured on the demo route in simulation (indoor, 0.35 m/s, seeds 1–4, 10 Hz camera): mean
cross-track 4.7 cm with Table 1's K_θ = 0.01 and raw offsets; 3.0 cm gated with K_θ = 0.05;
2.8 cm with innovation, gate and K_θ = 0.1 (the defaults).
A frame whose best correlation is below ``correction_min_correlation`` (the lost threshold, 0.2)
makes no correction: a view mostly blocked by a person still correlates above ρ̄ = 0.1 and its
consistent false offsets pass the gate.
Along-path: centroid of the thresholded, normalised correlations over teach images
n−SR'−1 … n+SR' with weights (j − n) + 0.5, minus odometry's (u − 0.5); d_c = −K_p·pos·Δg.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence

from retrace.core.angles import wrap_angle


def heading_correction(
    delta_prev_rad: float, delta_next_rad: float, rho_prev: float, rho_next: float, u: float,
    gain: float, threshold: float, turning: bool,
) -> float:
    """rc (rad, CCW positive) for one frame; 0 on turns, unrecognised images or u outside [0, 1]."""
    if turning or max(rho_prev, rho_next) < threshold or u < 0.0 or u > 1.0:
        return 0.0
    return gain * ((1.0 - u) * delta_prev_rad + u * delta_next_rad)


def heading_innovations(
    delta_prev_rad: float, delta_next_rad: float, believed_yaw_rad: float, yaw_prev_rad: float,
    yaw_next_rad: float,
) -> tuple[float, float]:
    """δ_j + wrap_angle(θ − θ_j) for keyframes n−1, n: the image offsets odometry does not explain."""
    return (delta_prev_rad + wrap_angle(believed_yaw_rad - yaw_prev_rad),
            delta_next_rad + wrap_angle(believed_yaw_rad - yaw_next_rad))


def consistent_heading(delta_rad: float, recent_rad: Sequence[float], gate_deg: float) -> bool:
    """Whether this frame's Δθ is to be trusted: within ``gate_deg`` of the median of the recent
    frames' Δθ and its own (a lone false peak is far from it; a real offset, seen by every frame,
    is the median), or, with fewer than two recent frames, within the gate of zero. Gate 0: all."""
    if gate_deg <= 0.0:
        return True
    gate = math.radians(gate_deg)
    if len(recent_rad) < 2:
        return abs(delta_rad) <= gate
    return abs(delta_rad - statistics.median([*recent_rad, delta_rad])) <= gate


def reduced_search_range(n: int, count: int, search_range: int) -> int:
    """SR' = min(SR, n − 1, N − n − 1): symmetric window inside the route (docs/visual-planner.md §11 item 10)."""
    return max(0, min(search_range, n - 1, count - n - 1))


def along_path_position(
    n: int, count: int, search_range: int, correlations: Mapping[int, float], u: float, threshold: float
) -> float | None:
    """pos (in goal spacings, > 0: further along than odometry believes), or None if nothing matched.

    Uses teach indices n−SR'−1 … n+SR' (2·SR'+2 of them; n+SR'+1 is not used), weights
    (j − n) + 0.5; skipped when Σρ̂ = 0 (docs/visual-planner.md §11 item 9).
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
