"""The corridor dataset (tests/data/corridor, MIT, Milford IJRR 2013) as a repeat-mode scenario.

The taught route is ``ref/`` with keyframes 0.1 m apart on a straight line; the repeat run is
``query/`` with odometry that advances 0.1 m per query frame times a scale error. Frames can be
shown several times each (a camera faster than the keyframe spacing), with odometry
interpolated in between. Localisation accuracy is the fraction of query frames whose belief
keyframe is one the ground truth accepts (refs i−2 … i+2, ≥ 59 counted as 59).
"""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np

from retrace.core.localisation import RepeatLocaliser
from retrace.core.planner_config import CameraSettings, PlannerConfig
from retrace.core.vision import prepare_query, prepare_reference, preprocess
from retrace.core.vision.ncc import best_offsets

DATA = Path(__file__).resolve().parents[1] / "data" / "corridor"
SPACING_M = 0.1
#: The camera of this fisheye set, as `retrace camera --crop-top 0.4` would declare it: the
#: forward-looking band (rim and ceiling dropped). Teach stores it in the route; repeat uses it.
CORRIDOR_CAMERA = CameraSettings(crop_top=0.4)
CORRIDOR_CONFIG = CORRIDOR_CAMERA.applied_to(PlannerConfig())


def ground_truth() -> dict[int, set[int]]:
    with open(DATA / "ground_truth.csv") as handle:
        return {int(r["query"]): {min(int(v), 59) for v in r["matching_refs"].split()}
                for r in csv.DictReader(handle)}


def load(config: PlannerConfig) -> tuple[np.ndarray, list[np.ndarray]]:
    def prep(path: Path) -> np.ndarray:
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        assert image is not None, path
        return preprocess(image, config.image.width_px, config.image.height_px, config.image.patch_size_px,
                          config.image.crop_top, config.image.crop_bottom)

    refs = np.stack([prep(p) for p in sorted((DATA / "ref").glob("*.jpg"))])
    queries = [prep(p) for p in sorted((DATA / "query").glob("*.jpg"))]
    return refs, queries


def follow(config: PlannerConfig, odom_scale: float, frames_per_step: int,
           data: tuple[np.ndarray, list[np.ndarray]] | None = None) -> tuple[float, list[int]]:
    """Repeat the query run frame by frame from the start; (accuracy, belief keyframe per frame)."""
    refs, queries = data or load(config)
    truth = ground_truth()
    poses = np.array([(SPACING_M * i, 0.0, 0.0) for i in range(len(refs))])
    loc = RepeatLocaliser(poses, prepare_reference(refs, config.image.search_range_px), config)
    stamp, beliefs = 0, []
    step_ns = int(0.3e9 / frames_per_step)  # 0.33 m/s
    for i, query in enumerate(queries):
        for r in range(frames_per_step):
            f = max(0.0, i - 0.5 + (r + 0.5) / frames_per_step) if frames_per_step > 1 else float(i)
            stamp += step_ns
            loc.on_odometry(stamp, (SPACING_M * f * odom_scale, 0.0, 0.0))
            loc.on_image(stamp + 1, query)
        beliefs.append(loc.belief_keyframe)
    accuracy = float(np.mean([b in truth[i] for i, b in enumerate(beliefs)]))
    return accuracy, beliefs


def argmax_accuracy(data: tuple[np.ndarray, list[np.ndarray]], search_range_px: int = 75) -> float:
    """A plain per-frame argmax over all references."""
    refs, queries = data
    truth = ground_truth()
    bank = prepare_reference(refs, search_range_px)
    hits = [int(np.argmax(best_offsets(bank, prepare_query(q, bank))[1])) in truth[i]
            for i, q in enumerate(queries)]
    return float(np.mean(hits))
