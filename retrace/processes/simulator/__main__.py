"""``python -m retrace.processes.simulator``: the simulated Jackal."""

from retrace.processes.simulator.process import main

raise SystemExit(main())
