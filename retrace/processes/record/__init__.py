"""The ``retrace record`` process: subscribes to a namespace and writes every message to MCAP."""
