"""The ``retrace view`` process: a live Foxglove WebSocket server of a robot's namespace."""
