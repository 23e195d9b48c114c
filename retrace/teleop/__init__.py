"""Driving the robot by hand: keyboard keys and gamepad events turned into velocity commands (pure)."""
