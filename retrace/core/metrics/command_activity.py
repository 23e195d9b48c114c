"""Command activity / chattering of the commands actually sent (docs/metrics.md §6.2 diagnostics)."""

from __future__ import annotations

import dataclasses

import numpy as np

from retrace.core.metrics.config import MetricsConfig
from retrace.core.metrics.trajectory import Commands

NAN = float("nan")


@dataclasses.dataclass(frozen=True)
class CommandActivity:
    """TV_v, TV_ω per second, ω sign changes per second (|ω| > threshold), saturated fraction."""

    tv_speed_mps_per_s: float
    tv_yaw_rate_radps_per_s: float
    yaw_rate_sign_changes_per_s: float
    saturated_fraction: float
    command_count: int
    duration_s: float = dataclasses.field(metadata={"scalar": None})  # the window's, about


def command_activity(commands: Commands, config: MetricsConfig | None = None) -> CommandActivity:
    """TV = Σ|u_{k+1} − u_k| / T over the commands' span T; compare at equal control rates."""
    config = config or MetricsConfig()
    n = len(commands)
    duration = float(commands.t_s[-1] - commands.t_s[0]) if n else 0.0
    if n < 2 or duration <= 0.0:
        return CommandActivity(NAN, NAN, NAN, NAN, n, duration)
    v, w = commands.vx_mps, commands.omega_radps
    active = w[np.abs(w) > config.chatter_yaw_rate_threshold_radps]
    sign_changes = int(np.count_nonzero(np.diff(np.sign(active)) != 0)) if active.size > 1 else 0
    margin = 1.0 - config.saturation_relative_margin
    saturated = (np.abs(v) >= margin * config.command_max_speed_mps) | (
        np.abs(w) >= margin * config.command_max_yaw_rate_radps
    )
    return CommandActivity(
        tv_speed_mps_per_s=float(np.sum(np.abs(np.diff(v))) / duration),
        tv_yaw_rate_radps_per_s=float(np.sum(np.abs(np.diff(w))) / duration),
        yaw_rate_sign_changes_per_s=sign_changes / duration,
        saturated_fraction=float(np.mean(saturated)),
        command_count=n,
        duration_s=duration,
    )
