"""Planner benchmark: cost per camera frame of matching against 2·K_s + 3 keyframes, next to a
straightforward numpy reference implementation of the same matching and to the public code's
method (docs/visual-planner.md §5.3), ratios measured in this run; and the corridor route-following
localisation accuracy.

Run:  python benchmarks/bench_planner.py      (about 30 s; prints a table)
Numbers are for this machine under its current load; compare the ratio, measured in one run.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from retrace.core.localisation import RepeatLocaliser
from retrace.core.planner_config import PlannerConfig
from retrace.core.vision import prepare_reference, preprocess
from retrace.core.vision.ncc import match_window

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "corridor"


def reference_matching(refs: list[np.ndarray], query: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Straightforward exact NCC: pad each reference, loop over offsets, Pearson with numpy."""
    offsets, correlations = [], []
    _rows, cols = query.shape
    q = query - query.mean()
    q_norm = np.sqrt(np.sum(q * q))
    for ref in refs:
        padded = np.pad(ref, ((0, 0), (d, d)))
        curve = np.zeros(2 * d + 1)
        for k in range(2 * d + 1):
            window = padded[:, k:k + cols]
            w = window - window.mean()
            denom = np.sqrt(np.sum(w * w)) * q_norm
            curve[k] = np.sum(w * q) / denom if denom > 0 else 0.0
        best = int(np.argmax(curve))
        offsets.append(best - d)
        correlations.append(curve[best])
    return np.array(offsets), np.array(correlations)


def public_code_matching(refs: list[np.ndarray], query: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """The public code's NCC as docs/visual-planner.md §5.3 describes it: the padded reference shifted to ≥ 0,
    the numerator offset by offset, window sums over W − 1 columns (not exactly Pearson)."""
    offsets, correlations = [], []
    rows, cols = query.shape
    n = rows * cols
    q0 = query - query.mean()
    q_energy = np.sum(q0 * q0)
    for ref in refs:
        padded = np.pad(ref, ((0, 0), (d, d)))
        padded = padded - min(0.0, padded.min())
        col1 = np.cumsum(padded.sum(axis=0))
        col2 = np.cumsum((padded * padded).sum(axis=0))
        s1 = col1[cols - 1:] - col1[:-(cols - 1)]
        s2 = col2[cols - 1:] - col2[:-(cols - 1)]
        numerators = np.array([np.sum(padded[:, k:k + cols] * q0) for k in range(2 * d + 1)])
        curve = numerators / np.sqrt((s2 - s1 * s1 / n) * q_energy)
        best = int(np.argmax(curve))
        offsets.append(best - d)
        correlations.append(curve[best])
    return np.array(offsets), np.array(correlations)


def timed(fn, repeats: int) -> float:
    """Median seconds per call."""
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def main(argv: list[str] | None = None) -> int:
    """Print the per-frame cost, the reference's cost, their ratio and the corridor accuracy."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=300, help="camera frames timed")
    args = parser.parse_args(argv)
    cfg = PlannerConfig()
    window = 2 * cfg.search.neighbours + 3
    frames = [cv2.imread(str(p), cv2.IMREAD_COLOR) for p in sorted((DATA / "ref").glob("*.jpg"))]
    queries = [cv2.imread(str(p), cv2.IMREAD_COLOR) for p in sorted((DATA / "query").glob("*.jpg"))]
    refs = np.stack([preprocess(f) for f in frames])
    bank = prepare_reference(refs, cfg.image.search_range_px)
    normalised_queries = [preprocess(q) for q in queries]

    def planner_match(i: int) -> tuple[np.ndarray, np.ndarray]:
        lo = max(0, min(i, len(refs) - window))  # as the localiser does
        return match_window(bank, normalised_queries[i % len(queries)], lo, lo + window)

    # Same answers as the reference (offsets exactly, correlations to 1e-9).
    for i in (5, 30, 50):
        lo = max(0, min(i, len(refs) - window))
        ours = planner_match(i)
        theirs = reference_matching(list(refs[lo:lo + window]), normalised_queries[i], cfg.image.search_range_px)
        assert np.array_equal(ours[0], theirs[0]) and np.allclose(ours[1], theirs[1], atol=1e-9)

    counter = iter(range(10**9))
    match_s = timed(lambda: planner_match(next(counter) % 60), args.frames)

    def planner_match_with_preprocess(i: int) -> None:
        lo = max(0, min(i, len(refs) - window))
        match_window(bank, preprocess(queries[i]), lo, lo + window)

    full_s = timed(lambda: planner_match_with_preprocess(next(counter) % 60), args.frames)
    ref_s = timed(lambda: reference_matching(list(refs[10:10 + window]), normalised_queries[12],
                                             cfg.image.search_range_px), max(5, args.frames // 30))
    public_s = timed(lambda: public_code_matching(list(refs[10:10 + window]), normalised_queries[12],
                                                  cfg.image.search_range_px), max(5, args.frames // 10))
    same = sum(np.array_equal(planner_match(i)[0], public_code_matching(
        list(refs[max(0, min(i, len(refs) - window)):][:window]), normalised_queries[i], cfg.image.search_range_px)[0])
        for i in range(0, 60, 6))
    # The localiser's whole image step (matching + corrections + sequence vote), in steady state.
    loc = RepeatLocaliser(np.array([(0.1 * i, 0.0, 0.0) for i in range(60)]), bank, cfg)
    loc.on_odometry(1, (0.0, 0.0, 0.0))
    loc.on_image(2, normalised_queries[0])
    stamp = [10]

    def localiser_step() -> None:
        stamp[0] += 10_000_000
        loc.on_odometry(stamp[0], (0.001 * stamp[0] / 1e7 % 5.0, 0.0, 0.0))
        loc.on_image(stamp[0] + 1, normalised_queries[(stamp[0] // 10_000_000) % 60])

    loc_s = timed(localiser_step, args.frames)

    print(f"planner per camera frame, {window} keyframes x {2 * cfg.image.search_range_px + 1} offsets "
          f"({cfg.image.width_px}x{cfg.image.height_px}):")
    print(f"  matching (FFT NCC, precomputed keyframes)   {match_s * 1e3:8.3f} ms")
    print(f"  + preprocessing a 160x120 BGR frame         {full_s * 1e3:8.3f} ms")
    print(f"  localiser step (odometry + image)           {loc_s * 1e3:8.3f} ms")
    print(f"  numpy reference, per-offset Pearson loop    {ref_s * 1e3:8.3f} ms")
    print(f"  public code's method (docs/visual-planner.md §5.3, per offset)     {public_s * 1e3:8.3f} ms   "
          f"(same offsets on {same}/10 frames)")
    print(f"  speed-up (reference / matching)             {ref_s / match_s:8.1f} x")
    print(f"  speed-up (public code's method / matching)  {public_s / match_s:8.1f} x")
    print(f"  speed-up (reference / matching + preprocess){ref_s / full_s:8.1f} x")

    from tests.planner.corridor import CORRIDOR_CONFIG, argmax_accuracy, follow, load

    data = load(CORRIDOR_CONFIG)
    print("corridor route-following localisation (belief keyframe accepted by ground truth):")
    accs = []
    for scale in (0.9, 1.0, 1.1):
        for reps in (1, 3):
            acc, _ = follow(CORRIDOR_CONFIG, scale, reps, data=data)
            accs.append(acc)
            print(f"  odometry scale {scale:.1f}, {reps} camera frame(s) per keyframe   {100 * acc:6.1f} %")
    print(f"  mean                                        {100 * np.mean(accs):6.1f} %")
    odo = CORRIDOR_CONFIG.replace(path_gain=0.0, heading_gain=0.0, relocalisation_gain=0.0)
    print(f"  odometry only (scale 0.9 / 1.1)             {100 * follow(odo, 0.9, 1, data=data)[0]:6.1f} % / "
          f"{100 * follow(odo, 1.1, 1, data=data)[0]:.1f} %")
    print(f"  plain per-frame argmax over all references  {100 * argmax_accuracy(data):6.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
