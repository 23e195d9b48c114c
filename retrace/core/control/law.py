"""The interface every control law offers the controller process: ``step`` and ``reset``.

``step(state, reference, dt)`` validates its inputs (non-finite or absurd → zero command with a
reason), runs the law, and passes the result through the command limits, ramping from the last
command. ``reset(current_command)`` restarts the law's memory and makes the applied command the
ramp's starting point, so a newly selected controller continues from it (bumpless transfer).
Still pure in the sense of the core: no clock, no I/O; the only state is the law's memory.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

from retrace.core.control import limits as lim
from retrace.core.control.baseline import BaselineParams, baseline_command
from retrace.core.control.errors import TrackingReference, TrackingState
from retrace.core.control.limits import ZERO, Command, CommandLimits
from retrace.core.control.smc import SmcMemory, SmcParams, smc_step

#: dt outside this range (s) is refused: a stalled or replayed clock must not scale a ramp.
MIN_DT_S, MAX_DT_S = 1e-4, 0.5


def input_problem(state: TrackingState, ref: TrackingReference) -> str | None:
    """Why these inputs cannot be used (non-finite, absurd), or None if they can."""
    for label, values, bounds in (
        ("state", (state.x_m, state.y_m, state.yaw_rad, state.vx_mps, state.omega_radps),
         (lim.MAX_ABS_POSITION_M, lim.MAX_ABS_POSITION_M, 1e3, lim.MAX_ABS_SPEED_MPS,
          lim.MAX_ABS_YAW_RATE_RADPS)),
        ("reference", (ref.x_m, ref.y_m, ref.yaw_rad, ref.vx_mps, ref.omega_radps, ref.ax_mps2,
                       ref.alpha_radps2),
         (lim.MAX_ABS_POSITION_M, lim.MAX_ABS_POSITION_M, 1e3, lim.MAX_ABS_SPEED_MPS,
          lim.MAX_ABS_YAW_RATE_RADPS, lim.MAX_ABS_ACCEL_MPS2, lim.MAX_ABS_YAW_ACCEL_RADPS2)),
    ):
        for value, bound in zip(values, bounds, strict=True):
            if not math.isfinite(value):
                return f"{label} has a non-finite value ({value})"
            if abs(value) > bound:
                return f"{label} value {value} is beyond the plausible bound {bound}"
    return None


class ControlLaw(ABC):
    """A control law with validated inputs, command limits and bumpless restart."""

    name = "law"

    def __init__(self, limits: CommandLimits) -> None:
        limits.validate()
        self.limits = limits
        self.last_command = ZERO
        #: Why the last step commanded zero instead of the law's output ("" when it did not).
        self.last_problem = ""

    def step(self, state: TrackingState, reference: TrackingReference, dt_s: float) -> Command:
        """The next command: the law's output, limited and ramped; zero (with a reason) on bad input."""
        problem = input_problem(state, reference)
        if problem is None and not (math.isfinite(dt_s) and MIN_DT_S <= dt_s <= MAX_DT_S):
            problem = f"time step {dt_s} s outside [{MIN_DT_S}, {MAX_DT_S}]"
        if problem is None and reference.stop:
            problem = "reference asks to stop"
        if problem is None:
            raw = self._compute(state, reference, dt_s)
            if not raw.is_finite():
                problem = f"law produced a non-finite command ({raw.vx_mps}, {raw.omega_radps})"
        if problem is not None:
            self.last_problem = problem
            self._reset_memory()
            self.last_command = ZERO
            return ZERO
        self.last_problem = ""
        self.last_command = lim.limit(raw, self.last_command, self.limits, dt_s)
        return self.last_command

    def reset(self, current_command: Command = ZERO) -> None:
        """Forget the law's memory; the next output ramps from ``current_command`` (bumpless)."""
        self._reset_memory()
        self.last_command = current_command if current_command.is_finite() else ZERO

    def set_limits(self, limits: CommandLimits) -> None:
        """New command limits (validated)."""
        limits.validate()
        self.limits = limits

    @abstractmethod
    def gains(self) -> dict[str, float]:
        """The law's tunable values by name."""

    @abstractmethod
    def set_gains(self, changes: dict[str, float]) -> None:
        """Apply validated gain changes atomically; ValueError (nothing changed) otherwise."""

    @abstractmethod
    def _compute(self, state: TrackingState, reference: TrackingReference, dt_s: float) -> Command:
        """The raw command of the law (before limits)."""

    def _reset_memory(self) -> None:  # noqa: B027 - laws without memory need not override
        """Clear the law's internal memory (integrators)."""


class SmcLaw(ControlLaw):
    """The paper's sliding-mode controller (``retrace.core.control.smc``)."""

    name = "smc"

    def __init__(self, limits: CommandLimits, params: SmcParams | None = None) -> None:
        super().__init__(limits)
        self.params = params or SmcParams()
        self.params.validate()
        self.memory = SmcMemory()

    def gains(self) -> dict[str, float]:
        return self.params.as_dict()

    def set_gains(self, changes: dict[str, float]) -> None:
        self.params = self.params.updated(changes)

    def _compute(self, state: TrackingState, reference: TrackingReference, dt_s: float) -> Command:
        out, memory = smc_step(state, reference, self.params, self.memory, dt_s)
        # Anti-windup (clamping): an integrator whose command is cut by the speed limit does not
        # integrate. Without it, a reference that runs at the speed limit (no catch-up headroom:
        # the robot can never catch up) winds σ1 to its bound, and the robot drives on through the
        # next stop.
        keep1 = abs(out.vx_ref_mps) >= self.limits.speed_limit_mps
        keep2 = abs(out.omega_ref_radps) >= self.limits.max_yaw_rate_radps
        self.memory = SmcMemory(self.memory.sigma1 if keep1 else memory.sigma1,
                                self.memory.sigma2 if keep2 else memory.sigma2)
        return Command(out.vx_ref_mps, out.omega_ref_radps)

    def _reset_memory(self) -> None:
        self.memory = SmcMemory()


class BaselineLaw(ControlLaw):
    """Dall'Osto et al.'s drive-to-pose law; its v_max is the commanded maximum speed."""

    name = "baseline"

    def __init__(self, limits: CommandLimits, params: BaselineParams | None = None) -> None:
        super().__init__(limits)
        self.params = params or BaselineParams(v_max_mps=limits.max_speed_mps)
        self.params.validate()

    def gains(self) -> dict[str, float]:
        return self.params.as_dict()

    def set_gains(self, changes: dict[str, float]) -> None:
        self.params = self.params.updated(changes)

    def _compute(self, state: TrackingState, reference: TrackingReference, dt_s: float) -> Command:
        v, omega = baseline_command(state, reference, self.params)
        return Command(v, omega)


LAWS: dict[str, type[ControlLaw]] = {"smc": SmcLaw, "baseline": BaselineLaw}


def make_law(kind: str, limits: CommandLimits) -> ControlLaw:
    """A law by kind name (``smc`` or ``baseline``); ValueError for an unknown one."""
    if kind not in LAWS:
        raise ValueError(f"unknown control law {kind!r}; known: {', '.join(sorted(LAWS))}")
    return LAWS[kind](limits)


def parse_gains(pairs: dict[str, str]) -> dict[str, float]:
    """``{"k1": "16.5"}`` → ``{"k1": 16.5}``; ValueError naming a value that is not a finite number."""
    out: dict[str, float] = {}
    for key, text in pairs.items():
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"{key}={text!r} is not a number") from None
        if not math.isfinite(value):
            raise ValueError(f"{key}={text!r} is not finite")
        out[key] = value
    return out
