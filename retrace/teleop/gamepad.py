"""Gamepad teleop: Linux input events (evdev) → a velocity command, with a dead-man button.

The mapping is Clearpath's for the Jackal's PS4 pad (jackal_control ``teleop_ps4.yaml``): the
left stick's up/down is speed and its left/right the turn, L1 must be held to drive (dead man),
R1 held with it for turbo. Released, the pad sends one explicit zero and then nothing, so the
driver's watchdog stops the robot and a controller can take over. :class:`PadState` and
:func:`pad_command` are pure; :func:`open_pad` and :func:`read_events` are the thin part on
``evdev``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from typing import Any


@dataclasses.dataclass(frozen=True)
class PadMapping:
    """Axes and buttons by evdev code name, and the scales (m/s, rad/s at full stick)."""

    speed_axis: str = "ABS_Y"  # left stick up/down (up is negative in evdev)
    turn_axis: str = "ABS_X"  # left stick left/right
    deadman: str = "BTN_TL"  # L1
    turbo: str = "BTN_TR"  # R1
    speed_mps: float = 0.4
    turn_radps: float = 1.4
    turbo_speed_mps: float = 1.0
    turbo_turn_radps: float = 1.4
    deadzone: float = 0.05  # a stick nearer the centre than this (of full travel) is at rest


@dataclasses.dataclass
class PadState:
    """Axis positions in [−1, 1] (as the device reports them, down/right positive) and held buttons."""

    axes: dict[str, float] = dataclasses.field(default_factory=dict)
    buttons: set[str] = dataclasses.field(default_factory=set)

    def on_axis(self, name: str, value: int, minimum: int, maximum: int) -> None:
        """An absolute-axis event, scaled by the axis's range."""
        span = maximum - minimum
        self.axes[name] = 0.0 if span <= 0 else max(-1.0, min(1.0, 2.0 * (value - minimum) / span - 1.0))

    def on_button(self, name: str, pressed: bool) -> None:
        """A key event (a repeat, value 2, counts as held)."""
        if pressed:
            self.buttons.add(name)
        else:
            self.buttons.discard(name)


def _stick(value: float, deadzone: float) -> float:
    if abs(value) <= deadzone:
        return 0.0
    return (abs(value) - deadzone) / (1.0 - deadzone) * (1.0 if value > 0 else -1.0)


def pad_command(state: PadState, mapping: PadMapping = PadMapping()) -> tuple[float, float] | None:
    """(vx, ω) while the dead man is held, None when it is not. Stick up: forward; left: turn left."""
    if mapping.deadman not in state.buttons:
        return None
    turbo = mapping.turbo in state.buttons
    speed = mapping.turbo_speed_mps if turbo else mapping.speed_mps
    turn = mapping.turbo_turn_radps if turbo else mapping.turn_radps
    forward = -_stick(state.axes.get(mapping.speed_axis, 0.0), mapping.deadzone)
    left = -_stick(state.axes.get(mapping.turn_axis, 0.0), mapping.deadzone)
    return forward * speed, left * turn


def apply_event(state: PadState, event: Any, names: Callable[[int, int], str | None],
                ranges: dict[int, tuple[int, int]]) -> None:
    """Update ``state`` from one evdev ``InputEvent`` (``names(type, code)`` gives the code's name)."""
    from evdev import ecodes

    name = names(event.type, event.code)
    if name is None:
        return
    if event.type == ecodes.EV_ABS and event.code in ranges:
        state.on_axis(name, event.value, *ranges[event.code])
    elif event.type == ecodes.EV_KEY:
        state.on_button(name, event.value != 0)


def code_name(event_type: int, code: int) -> str | None:
    """evdev's name of a key or axis code (the first, where a code has several names)."""
    from evdev import ecodes

    table = {ecodes.EV_ABS: ecodes.ABS, ecodes.EV_KEY: {**ecodes.KEY, **ecodes.BTN}}.get(event_type)
    if table is None or code not in table:
        return None
    name = table[code]
    if isinstance(name, (list, tuple)):
        preferred = [n for n in name if n.startswith("BTN_")]
        return (preferred or list(name))[0]
    return str(name)


def open_pad(path: str | None) -> Any:
    """The evdev device at ``path``, or the first one with a left stick and L1/R1; OSError if none."""
    try:
        import evdev
    except ImportError:
        raise OSError("gamepad teleop needs the evdev package: pip install 'retrace[gamepad]'") from None
    from evdev import ecodes

    if path:
        return evdev.InputDevice(path)
    for candidate in evdev.list_devices():
        device = evdev.InputDevice(candidate)
        caps = device.capabilities()
        axes = {code if isinstance(code, int) else code[0] for code in caps.get(ecodes.EV_ABS, [])}
        if {ecodes.ABS_X, ecodes.ABS_Y} <= axes and {ecodes.BTN_TL, ecodes.BTN_TR} <= set(caps.get(ecodes.EV_KEY, [])):
            return device
        device.close()
    raise OSError("no gamepad found in /dev/input (give its event device, e.g. --gamepad /dev/input/event5)")


def axis_ranges(device: Any) -> dict[int, tuple[int, int]]:
    """(min, max) of each absolute axis of an evdev device."""
    from evdev import ecodes

    return {code: (info.min, info.max) for code, info in device.capabilities().get(ecodes.EV_ABS, [])}


def read_events(device: Any, state: PadState, lock: Any, stop: Any) -> None:
    """Apply the device's events to ``state`` (under ``lock``) until ``stop`` is set or it goes away."""
    import select

    ranges = axis_ranges(device)
    while not stop.is_set():
        ready, _, _ = select.select([device.fd], [], [], 0.1)
        if not ready:
            continue
        events: Iterable[Any] = device.read()
        with lock:
            for event in events:
                apply_event(state, event, code_name, ranges)
