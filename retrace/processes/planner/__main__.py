"""``python -m retrace.processes.planner teach|repeat ROUTE …``."""

import sys

from retrace.processes.planner import repeat, teach

_MODES = {"teach": teach.main, "repeat": repeat.main}

if len(sys.argv) < 2 or sys.argv[1] not in _MODES:
    print("usage: python -m retrace.processes.planner teach|repeat ROUTE [options]", file=sys.stderr)
    raise SystemExit(2)
raise SystemExit(_MODES[sys.argv[1]](sys.argv[2:]))
