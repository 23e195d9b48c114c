"""``python -m retrace`` is the same as the ``retrace`` command."""

from retrace.cli.main import main

raise SystemExit(main())
