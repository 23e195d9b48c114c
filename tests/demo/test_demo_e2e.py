"""End to end: `retrace demo` on the short route — every process real, on the simulator's
clock — succeeds within bounds, writes its outputs, and leaves no process behind."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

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
