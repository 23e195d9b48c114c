"""``python -m retrace.processes.camera``: the camera process."""

from retrace.processes.camera.node import main

raise SystemExit(main())
