"""``python -m retrace.processes.jackal_driver``: the Jackal base driver."""

from retrace.processes.jackal_driver.node import main

raise SystemExit(main())
