"""Ctrl-C and SIGTERM during a trial: both end it the same way, and a few steps may not be cut in two.

A trial stops on Ctrl-C (``KeyboardInterrupt``) with the robot stopped and its result
written; :func:`sigterm_as_keyboard_interrupt` makes SIGTERM (a scheduler, ``kill``) do
the same, and :func:`interrupts_deferred` holds both for the few statements that must
finish once begun (an event written and marked as written, the video finalised).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any


def sigterm_as_keyboard_interrupt(seen: threading.Event | None = None) -> Callable[[], None]:
    """Treat SIGTERM like Ctrl-C while a run is in progress; return the undo.

    Args:
        seen: Set when SIGTERM arrives. Python ignores (only prints) an exception raised
            in a finaliser or a weakref callback, so a signal whose handler runs there is
            lost as an exception; a loop that checks ``seen`` does not lose it.
    """
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum: int, frame: object) -> None:
        if seen is not None:
            seen.set()
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, handler)
    # A handler set outside Python reads back as None, which cannot be set again: the default then.
    return lambda: signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM until the block ends, then deliver the first that came.

    For the few statements that must not be cut in two (an event written and marked as
    written; the video finalised). A signal that arrives meanwhile is raised again once
    the previous handlers are back, so it has the effect it would have had (a
    ``KeyboardInterrupt`` under Python's and :func:`sigterm_as_keyboard_interrupt`'s
    handlers). Outside the main thread, where Python never runs signal handlers, and for
    a signal whose handler was not set from Python, nothing is held.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []

    def hold(signum: int, _frame: object) -> None:
        caught.append(signum)

    previous: dict[int, Any] = {}
    try:
        for signum in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(signum)
            if handler is not None:
                previous[signum] = handler
                signal.signal(signum, hold)
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if caught:
            signal.raise_signal(caught[0])
