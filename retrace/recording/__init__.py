"""Recording retrace's Zenoh traffic to MCAP, reading it back robustly, and replaying it.

``schemas`` (MCAP schema per message type, generated from :mod:`retrace.messages`), ``writer``
(crash-bounded MCAP writer), ``reader`` (reader that reports corrupt offsets and keeps the rest),
``recover`` (truncated file → complete file), ``replay`` (pure scheduling of a replay),
``foxglove_export`` and ``plot`` (viewing).
"""
