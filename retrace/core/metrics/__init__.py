"""Evaluation metrics for teach-and-repeat runs (docs/metrics.md): pure functions on numpy arrays.

Entry points: :func:`evaluate_run` (one run against the teach ground truth → :class:`RunReport`),
:func:`aggregate` (runs → summary dict). Their presentation (the paper's Table 2 layout) is
``retrace.demo.table``.
"""

from retrace.core.metrics.config import MetricsConfig, SuccessThresholds
from retrace.core.metrics.planner_quality import PlannerFrames
from retrace.core.metrics.report import RunReport, aggregate, evaluate_run
from retrace.core.metrics.trajectory import Commands, Trajectory, resample

__all__ = [
    "Commands",
    "MetricsConfig",
    "PlannerFrames",
    "RunReport",
    "SuccessThresholds",
    "Trajectory",
    "aggregate",
    "evaluate_run",
    "resample",
]
