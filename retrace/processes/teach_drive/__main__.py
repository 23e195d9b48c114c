"""``python -m retrace.processes.teach_drive``."""

from retrace.processes.teach_drive.node import main

raise SystemExit(main())
