"""Paired A/B comparison of two planner settings over seeds (core/metrics/comparison.py)."""

from __future__ import annotations

import math

import pytest

from retrace.core.metrics.comparison import COMPARED, compare_runs, format_comparison, paired_difference
from retrace.demo.sweep import EvalCase, compare_cases, comparison_of


def test_paired_difference_is_the_mean_of_the_per_seed_differences_with_its_standard_error() -> None:
    d = paired_difference([1.0, 2.0, 3.0], [1.5, 2.5, 2.0])  # B − A: +0.5, +0.5, −1.0
    assert (d.count, d.mean_a, d.mean_b) == (3, 2.0, 2.0)
    assert d.mean_difference == pytest.approx(0.0)
    assert d.standard_error == pytest.approx(math.sqrt((0.25 + 0.25 + 1.0) / 2 / 3))
    assert d.b_lower == 1


def test_a_seed_not_measured_by_either_setting_is_left_out_of_the_pairs() -> None:
    d = paired_difference([1.0, float("nan"), 3.0], [2.0, 5.0, float("inf")])
    assert (d.count, d.mean_difference, d.b_lower) == (1, 1.0, 0)
    assert math.isnan(d.standard_error)  # one pair has no spread
    assert paired_difference([], []).count == 0
    with pytest.raises(ValueError, match="2 values of A but 1 of B"):
        paired_difference([1.0, 2.0], [1.0])


def test_runs_are_paired_by_seed_and_failed_runs_drop_out() -> None:
    a = {1: {"cross_track_mean_m": 0.030}, 2: {"cross_track_mean_m": 0.020}, 3: {"cross_track_mean_m": 0.025}}
    b = {1: {"cross_track_mean_m": 0.028}, 2: {"cross_track_mean_m": None}, 4: {"cross_track_mean_m": 0.01}}
    out = compare_runs(a, b)
    assert set(out) == {name for name, _, _ in COMPARED}
    d = out["cross_track_mean_m"]
    assert (d.count, d.b_lower) == (1, 1) and d.mean_difference == pytest.approx(-0.002)
    assert out["mae_yaw_deg"].count == 0  # measured by neither
    table = format_comparison(out, "defaults", "--set heading_gain=0.05")
    assert "B: --set heading_gain=0.05" in table
    assert "reading (i)" in table and "-0.20" in table and "1/1" in table


def test_compare_cases_pair_a_and_b_per_seed_and_refuse_what_the_planner_would() -> None:
    cases = compare_cases([4, 7], "baseline", "wet-grass", 0.6, ("--set", "heading_gain=0.05"))
    assert [(c.group, c.seed, c.planner_args) for c in cases] == [
        ("A", 4, ()), ("B", 4, ("--set", "heading_gain=0.05")), ("A", 7, ()), ("B", 7, ("--set", "heading_gain=0.05"))]
    assert {(c.controller, c.terrain, c.speed_mps) for c in cases} == {("baseline", "wet-grass", 0.6)}
    for bad, why in (((), "needs planner arguments"), (("--set", "no_such_key=1"), "unknown planner parameter"),
                     (("--bogus",), "not planner arguments"), (("--set", "heading_gain=fast"), "expected a number"),
                     (("--set",), "expected one argument")):
        with pytest.raises(ValueError, match=why):
            compare_cases([1], "smc", "indoor", 0.35, bad)


def test_only_an_a_b_sweep_has_a_comparison() -> None:
    def run(case: EvalCase, cross_track: float) -> dict:
        return {"case": {"group": case.group, "seed": case.seed}, "scalars": {"cross_track_mean_m": cross_track}}
    cases = compare_cases([1, 2], "smc", "indoor", 0.35, ("--paper",))
    runs = [run(c, 0.03 if c.group == "A" else 0.04) for c in cases]
    d = comparison_of(runs)["cross_track_mean_m"]  # type: ignore[index]
    assert d.count == 2 and d.mean_difference == pytest.approx(0.01) and d.standard_error == pytest.approx(0.0)
    assert comparison_of([run(EvalCase("main", "smc", 0.35, "indoor", 1), 0.03)]) is None
    assert comparison_of([]) is None
