"""The functional core: pure functions and dataclasses on numpy arrays. No I/O, no clock."""
