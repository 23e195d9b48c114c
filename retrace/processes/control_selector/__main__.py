"""``python -m retrace.processes.control_selector``: the controller mux."""

from retrace.processes.control_selector.node import main

raise SystemExit(main())
