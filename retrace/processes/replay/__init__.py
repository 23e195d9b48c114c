"""The ``retrace replay`` process: publishes a recording back onto Zenoh with its timing."""
