"""End to end: `retrace demo` on the short route — every process real, on the simulator's
clock — succeeds within bounds, writes its outputs, and leaves no process behind."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from retrace.demo.sweep import EvalCase, write_results
from tests.conftest import ROOT

pytestmark = pytest.mark.slow


def _processes_mentioning(text: str) -> list[str]:
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmdline and "pytest" not in cmdline:
            found.append(f"{pid}: {cmdline}")
    return found


def test_demo_short_route(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "-m", "retrace", "demo", "--route", "short", "--rate", "2", "--run-dir", str(run_dir),
         "--json", str(tmp_path / "demo.json")],
        capture_output=True, text=True, timeout=600, cwd=ROOT, env={**os.environ, "RETRACE_LOG_LEVEL": "WARNING"},
    )
    assert result.returncode == 0, result.stdout + result.stderr[-3000:]
    assert "| smc indoor 0.35 m/s |" in result.stdout
    body = json.loads((tmp_path / "demo.json").read_text())
    run = body["run"]
    assert body["summary"]["successes"] == 1
    assert body["summary"]["stability"] == "stable"
    # accuracy bounds: a regression in any process (planner, controller, driver, sim) breaks these
    assert run["cross_track_mean_m"] < 0.08
    assert run["cross_track_max_m"] < 0.2
    assert run["keyframe_distance_mean_m"] < 0.1
    assert run["ref_distance_mean_m"] < 0.2
    assert run["final_position_m"] < 0.15
    for name in ("teach.mcap", "repeat.mcap", "figure4.png", "route/manifest.json"):
        assert (run_dir / name).is_file(), name
    assert _processes_mentioning(str(run_dir)) == []

    # `retrace eval --reevaluate` evaluates a sweep's recordings again: laid out as a one-case
    # sweep, the demo's recordings give the demo's figures back (same metrics code).
    sweep = tmp_path / "sweep"
    case = EvalCase("main", "smc", 0.35, "indoor", 1)
    (sweep / "teach" / "indoor-s1-0").mkdir(parents=True)
    (sweep / case.slug).mkdir()
    shutil.copy(run_dir / "teach.mcap", sweep / "teach" / "indoor-s1-0" / "teach.mcap")
    shutil.copytree(run_dir / "route", sweep / "teach" / "indoor-s1-0" / "route")
    shutil.copy(run_dir / "repeat.mcap", sweep / case.slug / "repeat.mcap")
    write_results(sweep / "eval.json", {"runs": [{"case": dataclasses.asdict(case)}]})
    again = subprocess.run([sys.executable, "-m", "retrace", "eval", "--reevaluate", str(sweep)],
                           capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert again.returncode == 0, again.stderr[-3000:]
    rerun = json.loads((sweep / "eval.json").read_text())["runs"][0]
    assert rerun["succeeded"] and rerun["scalars"]["cross_track_mean_m"] == pytest.approx(run["cross_track_mean_m"])
    # An interrupted sweep (no eval.json) gives the runs it finished; the ones it never reached are "not run".
    (sweep / "eval.json").unlink()
    partial = subprocess.run([sys.executable, "-m", "retrace", "eval", "--reevaluate", str(sweep), "--seeds", "1",
                              "--no-sensitivity"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert partial.returncode == 0, partial.stderr[-3000:]
    runs = json.loads((sweep / "eval.json").read_text())["runs"]
    assert runs[0]["scalars"]["cross_track_mean_m"] == pytest.approx(run["cross_track_mean_m"])
    assert len(runs) == 12 and all(r.get("not_run") for r in runs[1:])
    assert "Not run (the sweep was interrupted): 11 of 12 runs" in partial.stdout

    # `retrace eval --compare` pairs B with A seed by seed: the same recording as both A and B
    # differs by exactly zero, and the table and the JSON say so.
    ab = tmp_path / "ab"
    shutil.copytree(sweep / "teach", ab / "teach")
    cases = [EvalCase("A", "smc", 0.35, "indoor", 1),
             EvalCase("B", "smc", 0.35, "indoor", 1, ("--set", "heading_gain=0.05"))]
    for c in cases:
        (ab / c.slug).mkdir()
        shutil.copy(run_dir / "repeat.mcap", ab / c.slug / "repeat.mcap")
    write_results(ab / "eval.json", {"runs": [{"case": dataclasses.asdict(c)} for c in cases]})
    compared = subprocess.run([sys.executable, "-m", "retrace", "eval", "--reevaluate", str(ab)],
                              capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert compared.returncode == 0, compared.stderr[-3000:]
    assert "B: --set heading_gain=0.05" in compared.stdout
    difference = json.loads((ab / "eval.json").read_text())["comparison"]["cross_track_mean_m"]
    assert difference["count"] == 1 and difference["mean_difference"] == 0.0
    assert difference["mean_a"] == pytest.approx(run["cross_track_mean_m"])
