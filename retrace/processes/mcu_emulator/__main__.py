"""``python -m retrace.processes.mcu_emulator``: the emulated Jackal MCU."""

from retrace.processes.mcu_emulator.process import main

raise SystemExit(main())
