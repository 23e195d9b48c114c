"""A stand-in for the Jackal's motor-control MCU on a pty, for tests and bench runs without a robot."""
