"""Paired comparison of two planner settings run on the same seeds (same teach, same noise).

The simulator's per-seed spread (about 0.8 cm of mean cross-track error between seeds) is far
larger than most changes worth measuring, so two settings are compared seed by seed: the mean of
the per-seed differences B − A and its standard error, not the difference of two noisy means.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from collections.abc import Mapping, Sequence
from typing import Any

#: The figures a comparison reports: (scalar of RunReport.scalars(), label, scale to the unit shown).
COMPARED: tuple[tuple[str, str, float], ...] = (
    ("cross_track_mean_m", "cross-track mean, reading (i) [cm]", 100.0),
    ("ref_distance_mean_m", "reference distance mean, reading (ii) [cm]", 100.0),
    ("keyframe_distance_mean_m", "keyframe distance mean, reading (iii) [cm]", 100.0),
    ("cross_track_max_m", "cross-track max [cm]", 100.0),
    ("mae_yaw_deg", "MAE θ [deg]", 1.0),
)


@dataclasses.dataclass(frozen=True)
class PairedDifference:
    """B − A over the seeds both settings measured: means, mean difference and its standard error."""

    count: int
    mean_a: float
    mean_b: float
    mean_difference: float
    standard_error: float  # of the mean difference; NaN with fewer than two pairs
    b_lower: int  # seeds on which B measured less than A


def paired_difference(a: Sequence[float], b: Sequence[float]) -> PairedDifference:
    """Statistics of b[i] − a[i] over the pairs where both are finite."""
    if len(a) != len(b):
        raise ValueError(f"{len(a)} values of A but {len(b)} of B")
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if math.isfinite(x) and math.isfinite(y)]
    n = len(pairs)
    if n == 0:
        nan = float("nan")
        return PairedDifference(0, nan, nan, nan, nan, 0)
    diffs = [y - x for x, y in pairs]
    se = statistics.stdev(diffs) / math.sqrt(n) if n > 1 else float("nan")
    return PairedDifference(n, statistics.fmean(x for x, _ in pairs), statistics.fmean(y for _, y in pairs),
                            statistics.fmean(diffs), se, sum(1 for d in diffs if d < 0))


def compare_runs(a: Mapping[int, Mapping[str, Any]], b: Mapping[int, Mapping[str, Any]]
                 ) -> dict[str, PairedDifference]:
    """Each COMPARED scalar paired by seed; ``a`` and ``b`` map a seed to its run's scalars.
    A seed that one setting did not measure (a failed run, a None) is left out of the pairs."""
    seeds = sorted(set(a) & set(b))

    def value(run: Mapping[str, Any], name: str) -> float:
        v = run.get(name)  # None: not measured (JSON has no NaN)
        return float("nan") if v is None else float(v)

    return {name: paired_difference([value(a[s], name) for s in seeds], [value(b[s], name) for s in seeds])
            for name, _, _ in COMPARED}


def format_comparison(differences: Mapping[str, PairedDifference], a_name: str, b_name: str) -> str:
    """A plain-text table: A, B, B − A ± standard error, and on how many seeds B was lower."""
    lines = [f"A: {a_name}", f"B: {b_name}", "",
             f"{'':44s} {'A':>8s} {'B':>8s} {'B − A':>8s} {'± s.e.':>7s}  B lower"]
    for name, label, scale in COMPARED:
        d = differences[name]
        lines.append(f"{label:44s} {d.mean_a * scale:8.2f} {d.mean_b * scale:8.2f} "
                     f"{d.mean_difference * scale:+8.2f} {d.standard_error * scale:7.2f}  {d.b_lower}/{d.count}")
    return "\n".join(lines)
