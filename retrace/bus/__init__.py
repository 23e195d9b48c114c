"""Zenoh transport: configs, the key scheme and the typed session wrapper."""

from retrace.bus.config import BusConfig
from retrace.bus.keys import Keys
from retrace.bus.session import Bus, Counters, Latest, Publisher

__all__ = ["Bus", "BusConfig", "Counters", "Keys", "Latest", "Publisher"]
