"""Camera frames outside the process: where they come from (sources), a camera's latency, and the
one codec between numpy frames and ``Image`` messages (frames)."""
