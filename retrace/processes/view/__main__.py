"""``python -m retrace.processes.view``: the live Foxglove viewer."""

from retrace.processes.view.node import main

raise SystemExit(main())
