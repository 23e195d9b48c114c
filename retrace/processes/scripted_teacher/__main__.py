"""``python -m retrace.processes.scripted_teacher``."""

from retrace.processes.scripted_teacher.process import main

raise SystemExit(main())
