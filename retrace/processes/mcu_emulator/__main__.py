"""``python -m retrace.processes.mcu_emulator``: the emulated Jackal MCU."""

from retrace.processes.mcu_emulator.node import main

raise SystemExit(main())
