"""Keyboard teleop: key handling (pure) and refusal without a terminal."""

from __future__ import annotations

import subprocess
import sys

from retrace.cli.teleop import TeleopCommand, apply_key
from tests.conftest import ROOT


def test_keys_change_the_command_within_limits() -> None:
    cmd = TeleopCommand()
    for key in "www":
        cmd = apply_key(cmd, key, 0.05, 0.1, 0.12, 1.0)
    assert cmd == TeleopCommand(0.12, 0.0)  # clamped at the maximum speed
    cmd = apply_key(apply_key(cmd, "a", 0.05, 0.1, 0.12, 1.0), "a", 0.05, 0.1, 0.12, 1.0)
    assert cmd.omega_radps == 0.2
    assert apply_key(cmd, "d", 0.05, 0.1, 0.12, 1.0).omega_radps == 0.1
    assert apply_key(cmd, " ", 0.05, 0.1, 0.12, 1.0) == TeleopCommand()
    assert apply_key(cmd, "z", 0.05, 0.1, 0.12, 1.0) == cmd
    assert apply_key(cmd, "q", 0.05, 0.1, 0.12, 1.0) is None


def test_teleop_needs_a_terminal(bus_env) -> None:
    out = subprocess.run([sys.executable, "-m", "retrace", "teleop"], stdin=subprocess.DEVNULL,
                         capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 2 and "terminal" in out.stderr
