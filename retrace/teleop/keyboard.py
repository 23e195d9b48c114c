"""Keyboard teleop: terminal bytes → key names → the command they set.

Arrow keys arrive as escape sequences (``ESC [ A`` … ``ESC [ D``, or ``ESC O A`` in application
mode); :func:`split_keys` turns a chunk read from the terminal into key names and keeps an
unfinished sequence for the next chunk.
"""

from __future__ import annotations

import dataclasses

#: Escape sequences of the arrow keys (normal and application cursor mode).
ARROWS = {"\x1b[A": "up", "\x1b[B": "down", "\x1b[C": "right", "\x1b[D": "left",
          "\x1bOA": "up", "\x1bOB": "down", "\x1bOC": "right", "\x1bOD": "left"}
#: Key names that do the same as a letter.
ALIASES = {"up": "w", "down": "s", "left": "a", "right": "d"}
HELP = "w/s or ↑/↓ speed, a/d or ←/→ turn, space stop, q quit"


@dataclasses.dataclass(frozen=True)
class TeleopCommand:
    """The command the keys have set: body speed and turn rate."""

    vx_mps: float = 0.0
    omega_radps: float = 0.0


def split_keys(data: str) -> tuple[list[str], str]:
    """Key names in ``data`` (single characters, or ``up``/``down``/``left``/``right``) and the
    unfinished escape sequence at its end, if any. A lone ESC, or an unknown sequence, is ``esc``."""
    keys: list[str] = []
    i = 0
    while i < len(data):
        if data[i] != "\x1b":
            keys.append(data[i])
            i += 1
            continue
        rest = data[i:i + 3]
        if rest in ARROWS:
            keys.append(ARROWS[rest])
            i += 3
        elif rest in ("\x1b", "\x1b[", "\x1bO"):
            return keys, data[i:]  # the rest of the sequence is still on its way
        else:
            keys.append("esc")
            i += 1
    return keys, ""


def apply_key(cmd: TeleopCommand, key: str, speed_step_mps: float, turn_step_radps: float,
              max_speed_mps: float, max_turn_radps: float) -> TeleopCommand | None:
    """The command after one key press; None for quit. Unknown keys change nothing."""
    key = ALIASES.get(key, key)
    vx, omega = cmd.vx_mps, cmd.omega_radps
    if key in ("q", "\x03"):
        return None
    if key == "w":
        vx += speed_step_mps
    elif key == "s":
        vx -= speed_step_mps
    elif key == "a":
        omega += turn_step_radps
    elif key == "d":
        omega -= turn_step_radps
    elif key in (" ", "x"):
        vx = omega = 0.0

    def clamp(value: float, limit: float) -> float:
        return max(-limit, min(limit, round(value, 6)))

    return TeleopCommand(clamp(vx, max_speed_mps), clamp(omega, max_turn_radps))
