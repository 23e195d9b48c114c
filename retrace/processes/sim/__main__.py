"""``python -m retrace.processes.sim``: the simulated Jackal."""

from retrace.processes.sim.node import main

raise SystemExit(main())
