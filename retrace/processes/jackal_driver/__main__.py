"""``python -m retrace.processes.jackal_driver``: the Jackal base driver."""

from retrace.processes.jackal_driver.process import main

raise SystemExit(main())
