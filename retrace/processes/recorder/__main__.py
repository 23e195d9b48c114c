"""``python -m retrace.processes.recorder``: the recorder process."""

from retrace.processes.recorder.process import main

raise SystemExit(main())
