"""``python -m retrace.processes.record``: the recorder process."""

from retrace.processes.record.node import main

raise SystemExit(main())
