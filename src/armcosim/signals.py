"""SIGINT and SIGTERM stop a run at the next communication point, never inside an FMU.

Python turns SIGINT into a ``KeyboardInterrupt`` raised in whatever Python code runs at
that moment.  During a co-simulation that is often a pythonfmu slave's ``do_step``, where
pythonfmu catches it and reports ``fmi2Fatal``: the run would end as an FMU failure
("trajectory: fmi2DoStep returned fatal ... KeyboardInterrupt").  SIGTERM, unhandled,
kills the process before anything is saved.

:func:`deferred_signals` replaces both handlers, for the duration of a run, by one that
only records the signal number in a flag (``stop[0]``).  The master checks the flag at
every communication point and stops there (status ``interrupted``); the command then
exits ``128 + signal``: 130 for SIGINT, 143 for SIGTERM (:class:`Interrupted`).  A second
SIGINT while the first is pending raises ``KeyboardInterrupt`` at once (an escape hatch
for a slave that never returns).  Outside the main thread (where Python cannot install
handlers) nothing changes.
"""
from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["Interrupted", "deferred_signals", "exit_code_for"]

_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal; ``signum`` and ``exit_code`` (``128 + signum``)."""

    def __init__(self, signum: int, message: str = ""):
        self.signum = int(signum) or int(signal.SIGINT)
        self.exit_code = 128 + self.signum
        super().__init__(message or f"interrupted by {_NAMES.get(self.signum, self.signum)}")


def exit_code_for(exc: BaseException) -> int:
    """130 for Ctrl-C, 143 for SIGTERM (``128 + signal``)."""
    return getattr(exc, "exit_code", 128 + int(signal.SIGINT))


@contextlib.contextmanager
def deferred_signals(stop: list | None = None) -> Iterator[list]:
    """Within the block, SIGINT/SIGTERM set ``stop[0] = signum`` instead of acting.

    Yields the flag list (a new ``[0]`` if none is given).  A signal whose handler was
    ``SIG_IGN`` stays ignored.  Nested use keeps the outer flag working: the inner handler
    sets both.
    """
    flag = stop if stop is not None else [0]
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        old = signal.getsignal(sig)
        if old is signal.SIG_IGN:
            continue
        outer = getattr(old, "__armcosim_flag__", None)

        def handler(signum, frame, outer=outer):
            if signum == signal.SIGINT and flag[0] == signal.SIGINT:
                raise KeyboardInterrupt     # second Ctrl-C: do not wait for the communication point
            flag[0] = signum
            if outer is not None:
                outer[0] = signum

        handler.__armcosim_flag__ = flag
        previous[sig] = old
        signal.signal(sig, handler)
    try:
        yield flag
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
