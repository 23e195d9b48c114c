"""``python -m retrace.processes.replay``: the replayer process."""

from retrace.processes.replay.node import main

raise SystemExit(main())
