"""Teleop: keyboard keys and arrows, the gamepad's dead man and stick (pure), refusals."""

from __future__ import annotations

import subprocess
import sys

import pytest

from retrace.cli.teleop import TeleopCommand, apply_key
from retrace.teleop.gamepad import PadState, apply_event, code_name, pad_command
from retrace.teleop.keyboard import split_keys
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


def test_arrow_keys_drive_like_wasd_and_split_sequences_are_kept() -> None:
    keys, rest = split_keys("w\x1b[A\x1b[D\x1b")
    assert keys == ["w", "up", "left"] and rest == "\x1b"  # an arrow whose bytes are still coming
    more, rest = split_keys(rest + "[Bq")
    assert more == ["down", "q"] and rest == ""
    assert split_keys("\x1bOC")[0] == ["right"]  # application cursor mode
    assert split_keys("\x1bx")[0] == ["esc", "x"]
    cmd = TeleopCommand()
    for key in ("up", "up", "left"):
        cmd = apply_key(cmd, key, 0.05, 0.1, 1.0, 1.0)
    assert cmd == TeleopCommand(0.1, 0.1)
    assert apply_key(cmd, "right", 0.05, 0.1, 1.0, 1.0) == TeleopCommand(0.1, 0.0)


def test_gamepad_needs_the_dead_man_and_follows_the_left_stick() -> None:
    from evdev import InputEvent, ecodes

    ranges = {ecodes.ABS_X: (0, 255), ecodes.ABS_Y: (0, 255)}
    state = PadState()

    def feed(*events: tuple[int, int, int]) -> tuple[float, float] | None:
        for kind, code, value in events:
            apply_event(state, InputEvent(0, 0, kind, code, value), code_name, ranges)
        return pad_command(state)

    stick_up_left = ((ecodes.EV_ABS, ecodes.ABS_Y, 0), (ecodes.EV_ABS, ecodes.ABS_X, 0))
    assert feed(*stick_up_left) is None  # L1 not held: no command at all
    vx, omega = feed((ecodes.EV_KEY, ecodes.BTN_TL, 1))
    assert vx == pytest.approx(0.4) and omega == pytest.approx(1.4)  # full stick forward and left
    vx, _ = feed((ecodes.EV_KEY, ecodes.BTN_TR, 1))
    assert vx == pytest.approx(1.0)  # turbo
    assert feed((ecodes.EV_ABS, ecodes.ABS_Y, 130), (ecodes.EV_ABS, ecodes.ABS_X, 126)) == (0.0, 0.0)  # dead zone
    vx, omega = feed((ecodes.EV_KEY, ecodes.BTN_TR, 0), (ecodes.EV_ABS, ecodes.ABS_Y, 255),
                     (ecodes.EV_ABS, ecodes.ABS_X, 255))
    assert vx == pytest.approx(-0.4) and omega == pytest.approx(-1.4)  # back and right
    assert feed((ecodes.EV_KEY, ecodes.BTN_TL, 0)) is None  # let go: nothing


def test_gamepad_teleop_without_a_pad_says_so(bus_env) -> None:
    out = subprocess.run([sys.executable, "-m", "retrace", "teleop", "--gamepad", "/dev/input/event-none"],
                         stdin=subprocess.DEVNULL, capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 1 and "retrace teleop:" in out.stderr and "Traceback" not in out.stderr
