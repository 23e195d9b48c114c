"""The scripted teach driver: drives a planned route in simulation, on ground truth."""
