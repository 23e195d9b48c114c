"""Diagnostic echo process: answers every Ping with a Pong (link latency, bus health)."""
