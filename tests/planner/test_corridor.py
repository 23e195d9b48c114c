"""Repeat-mode localisation on the real corridor images (tests/data/corridor)."""

from __future__ import annotations

import numpy as np

from tests.planner.corridor import CORRIDOR_CONFIG, argmax_accuracy, follow, load

SCENARIOS = [(scale, reps) for scale in (0.9, 1.0, 1.1) for reps in (1, 3)]


def test_route_following_localisation_accuracy() -> None:
    data = load(CORRIDOR_CONFIG)
    accuracy = {s: follow(CORRIDOR_CONFIG, *s, data=data)[0] for s in SCENARIOS}
    no_images = CORRIDOR_CONFIG.replace(path_gain=0.0, heading_gain=0.0, relocalisation_gain=0.0)
    odometry_only = {s: follow(no_images, *s, data=data)[0] for s in [(0.9, 1), (1.1, 1)]}
    plain = argmax_accuracy(data)
    print(f"\ncorridor accuracy {accuracy} mean {np.mean(list(accuracy.values())):.3f}; "
          f"odometry only {odometry_only}; per-frame argmax {plain:.3f}")
    assert np.mean(list(accuracy.values())) >= 0.9
    assert min(accuracy.values()) >= 0.7
    # The images do the work: wrong odometry alone walks off the accepted keyframes.
    for s, acc in odometry_only.items():
        assert accuracy[s] >= acc + 0.2
    assert plain <= 0.75


def test_dataset_is_in_the_project_with_its_licence() -> None:
    from tests.planner.corridor import DATA

    assert (DATA / "LICENSE-VPR-Bench.txt").is_file() and (DATA / "ReadMe.txt").is_file()
    assert len(list((DATA / "ref").glob("*.jpg"))) == 60 == len(list((DATA / "query").glob("*.jpg")))
