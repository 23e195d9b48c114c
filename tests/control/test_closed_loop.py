"""Closed-loop sweeps in the simulator's dynamics: the SMC converges in every case; the baseline
is run on the same cases and reported beside it (pytest -s prints the table)."""

from __future__ import annotations

import functools

import pytest

from tests.control.sweep import CONVERGED_M, run_terrain_sweep, summary
from tests.control.sweep import run_sweep as _run_sweep

run_sweep = functools.lru_cache(maxsize=None)(_run_sweep)  # both tests use the SMC sweep


def test_smc_converges_from_every_initial_error_with_uncertain_plant() -> None:
    results = run_sweep("smc", n=100)
    failures = [(case, round(res.final_m, 4)) for case, res in results if not res.final_m < CONVERGED_M]
    s = summary(results)
    print(f"\nSMC      100 cases: converged {s['converged']:.0%}, final median {s['final_median_m']:.4f} m, "
          f"max {s['final_max_m']:.4f} m, mean error {s['mean_error_m']:.4f} m")
    assert not failures, failures
    # the cases were hard: they started far off (the sweep is not trivially satisfied)
    assert max(res.max_m for _, res in results) > 0.4


def test_baseline_on_the_same_sweep_is_reported() -> None:
    smc = summary(run_sweep("smc", n=100))
    base = summary(run_sweep("baseline", n=100))
    print(f"\nbaseline 100 cases: converged {base['converged']:.0%}, final median {base['final_median_m']:.4f} m, "
          f"max {base['final_max_m']:.4f} m, mean error {base['mean_error_m']:.4f} m")
    # the baseline runs and stays bounded; on this sweep it tracks worse than the SMC (paper Table 2)
    assert base["final_max_m"] < 2.0
    assert base["mean_error_m"] > smc["mean_error_m"]


@pytest.mark.slow
def test_on_slipping_gravel_the_smc_tracks_better_than_the_baseline() -> None:
    """The simulator's SimulatedRobot (slip, skid, ICR variation) as the plant, true pose fed back."""
    smc = summary(run_terrain_sweep("smc", "gravel", n=6))
    base = summary(run_terrain_sweep("baseline", "gravel", n=6))
    print(f"\ngravel, 6 cases: SMC mean error {smc['mean_error_m']:.3f} m (final median "
          f"{smc['final_median_m']:.3f}), baseline {base['mean_error_m']:.3f} m "
          f"(final median {base['final_median_m']:.3f})")
    assert smc["mean_error_m"] < 0.15
    assert smc["mean_error_m"] < base["mean_error_m"]
