"""``python -m retrace.processes.pong``: the diagnostic echo process."""

from retrace.processes.pong.node import main

raise SystemExit(main())
