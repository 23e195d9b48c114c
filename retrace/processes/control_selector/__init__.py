"""Control selector process: the mux that forwards exactly one controller's command to ``cmd_vel``."""
