"""SIGTERM stops a process even when it lands while the main thread holds the stop event's lock."""

from __future__ import annotations

import argparse
import signal

from retrace.runtime.process import ProcessRuntime, add_process_arguments


def test_a_signal_inside_stop_event_wait_does_not_deadlock(bus_env) -> None:
    parser = argparse.ArgumentParser()
    add_process_arguments(parser)
    runtime = ProcessRuntime("pong", parser.parse_args([]))
    previous = signal.getsignal(signal.SIGTERM)
    try:
        # Event.wait() holds the event's internal, non-reentrant lock around its bookkeeping; a
        # signal handled at that moment used to call Event.set() on the same thread and block.
        with runtime.stop_event._cond:  # the lock Event.wait holds
            signal.raise_signal(signal.SIGTERM)  # the handler runs here, on this thread
        assert runtime.stop_event.wait(5.0)
    finally:
        signal.signal(signal.SIGTERM, previous)
        runtime.close()
