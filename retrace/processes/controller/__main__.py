"""``python -m retrace.processes.controller``: one control law as a process."""

from retrace.processes.controller.node import main

raise SystemExit(main())
