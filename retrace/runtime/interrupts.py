"""Ctrl-C and SIGTERM for commands that run child processes on their main thread (demo, eval).

The first SIGINT or SIGTERM raises in the main thread (KeyboardInterrupt, or SystemExit with
status 128 + signal), so that ``finally`` blocks stop the children. Stopping must never be cut
short by another signal (coreutils ``timeout`` sends two SIGTERMs, a user presses Ctrl-C
twice): a second signal raises nothing and only sets :data:`hurry`, which tells the stopping
code to kill what is left at once instead of waiting out its grace time. Inside
:func:`deferred` the first signal raises nothing either; it is raised on leaving the block.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import threading
from collections.abc import Iterator
from types import FrameType

#: Set by the second signal: stop now, without grace times.
hurry = threading.Event()


@dataclasses.dataclass
class _State:
    raised: bool = False  # the first signal has been raised in the main thread
    deferring: int = 0  # depth of deferred() blocks
    pending: int | None = None  # a signal that came inside deferred() before any was raised


_state = _State()


def _interrupt(signum: int) -> BaseException:
    return KeyboardInterrupt() if signum == signal.SIGINT else SystemExit(128 + signum)


def _on_signal(signum: int, _frame: FrameType | None) -> None:
    if _state.raised or _state.pending is not None:
        hurry.set()  # a second signal: what is still stopping is killed now
        return
    if _state.deferring:
        _state.pending = signum  # the first, while stopping: raised when the block ends
        return
    _state.raised = True
    raise _interrupt(signum)


def install() -> None:
    """Handle SIGINT and SIGTERM as described above (call from the main thread)."""
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """A block no signal interrupts (stopping children, starting one and noting its pid)."""
    _state.deferring += 1
    try:
        yield
    finally:
        _state.deferring -= 1
        if not _state.deferring and _state.pending is not None and not _state.raised:
            signum, _state.pending, _state.raised = _state.pending, None, True
            raise _interrupt(signum)
