"""``retrace sim``: the simulated Jackal (plant, slip, emulated MCU, clock and ground truth)."""
