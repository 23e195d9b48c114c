"""What every process shares: runtime (identity, status, shutdown) and clocks."""

from retrace.runtime.clock import BusClock, Clock, WallClock
from retrace.runtime.process import ProcessRuntime, add_process_arguments

__all__ = ["BusClock", "Clock", "ProcessRuntime", "WallClock", "add_process_arguments"]
