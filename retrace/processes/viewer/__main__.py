"""``python -m retrace.processes.viewer``: the live Foxglove viewer."""

from retrace.processes.viewer.process import main

raise SystemExit(main())
