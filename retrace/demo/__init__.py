"""`retrace demo` and `retrace eval`: the built-in route, its scripted teach drive, the
process pipeline that teaches and repeats it in simulation, and the paper-style report."""
