"""``python -m retrace.processes.camera``: the camera process."""

from retrace.processes.camera.process import main

raise SystemExit(main())
