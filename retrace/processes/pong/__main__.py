"""``python -m retrace.processes.pong``: the diagnostic echo process."""

from retrace.processes.pong.process import main

raise SystemExit(main())
