"""``python -m retrace.processes.replayer``: the replayer process."""

from retrace.processes.replayer.process import main

raise SystemExit(main())
