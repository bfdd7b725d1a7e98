"""SIGINT and SIGTERM stop a run at the next communication point, never inside an FMU.

Python turns SIGINT into a ``KeyboardInterrupt`` raised in whatever Python code runs at
that moment.  During a co-simulation that is often a pythonfmu slave's ``do_step``, where
pythonfmu catches it and reports ``fmi2Fatal``: the run would end as an FMU failure
("trajectory: fmi2DoStep returned fatal ... KeyboardInterrupt").  SIGTERM, unhandled,
kills the process before anything is saved.

:func:`deferred_signals` replaces both handlers, for the duration of a run, by one that
only records the signal number in a flag (``stop[0]``).  The master checks the flag at
every communication point and stops there (status ``interrupted``); the command then
exits ``128 + signal``: 130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP, 131 for SIGQUIT
(:class:`Interrupted`).  Outside a run, :func:`command_signals` makes the same signals
raise :class:`Interrupted` for the whole of a command.  A second
SIGINT while the first is pending raises ``KeyboardInterrupt`` at once (an escape hatch
for a slave that never returns).  Outside the main thread (where Python cannot install
handlers) nothing changes.
"""
from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["HANDLED", "Interrupted", "StopFlag", "command_signals", "deferred_signals", "exit_code_for",
           "signal_name"]

#: The signals a command handles: each stops it cleanly with exit code ``128 + signal``.
HANDLED = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT") if hasattr(signal, n))

_NAMES = {signal.SIGINT: "SIGINT (Ctrl-C)", signal.SIGTERM: "SIGTERM"}
_NAMES.update({getattr(signal, n): n for n in ("SIGHUP", "SIGQUIT") if hasattr(signal, n)})


def signal_name(signum: int) -> str:
    """``2 -> 'SIGINT (Ctrl-C)'``, ``15 -> 'SIGTERM'``, ``1 -> 'SIGHUP'``, ``3 -> 'SIGQUIT'``."""
    try:
        return _NAMES.get(int(signum)) or signal.Signals(int(signum)).name
    except ValueError:
        return f"signal {signum}"


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal; ``signum`` and ``exit_code`` (``128 + signum``)."""

    def __init__(self, signum: int, message: str = ""):
        self.signum = int(signum) or int(signal.SIGINT)
        self.exit_code = 128 + self.signum
        super().__init__(message or f"interrupted by {signal_name(self.signum)}")


class StopFlag(list):
    """A run's stop flag, ``[0]``: ``flag[0] = signum`` asks for a stop at the next communication
    point. It also sets ``flag.c_flag`` (a ``ctypes.c_int``), which the master's compiled stepping
    loop reads at each point: a signal handled while it steps (inside a pythonfmu slave's Python
    code, the only Python that runs then) stops the run where the Python loop would (issue 29)."""

    def __init__(self):
        import ctypes
        super().__init__([0])
        self.c_flag = ctypes.c_int(0)

    def __setitem__(self, index, value):
        super().__setitem__(index, value)
        if index == 0:
            self.c_flag.value = 1 if value else 0


def exit_code_for(exc: BaseException) -> int:
    """130 for Ctrl-C, 143 for SIGTERM, 129 SIGHUP, 131 SIGQUIT (``128 + signal``)."""
    return getattr(exc, "exit_code", 128 + int(signal.SIGINT))


def _raise_interrupted(signum, frame):
    raise Interrupted(signum)


@contextlib.contextmanager
def command_signals(*, ignore_after: bool = True) -> Iterator[None]:
    """For a whole command (``armcosim ...``): each of :data:`HANDLED` raises
    :class:`Interrupted` wherever Python code runs, so ``finally`` blocks, context
    managers and ``atexit`` run (temporary and extraction folders removed) and the
    command ends with one line and ``128 + signal``.  A run replaces these by
    :func:`deferred_signals` while it steps.  When the block ends (the command's work is
    done) the signals are ignored (``ignore_after``; else the handlers found are
    restored): one arriving while the process exits cannot end it by the default action
    (Python restores that at shutdown), half way through its clean-up.  Main thread
    only; a signal whose handler was ``SIG_IGN`` stays ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for sig in HANDLED:
        old = signal.getsignal(sig)
        if old is signal.SIG_IGN:
            continue
        previous[sig] = old
        signal.signal(sig, _raise_interrupted)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, signal.SIG_IGN if ignore_after else old)


@contextlib.contextmanager
def deferred_signals(stop: list | None = None) -> Iterator[list]:
    """Within the block, SIGINT/SIGTERM/SIGHUP/SIGQUIT set ``stop[0] = signum`` instead of acting.

    Yields the flag list (a new ``[0]`` if none is given).  A signal whose handler was
    ``SIG_IGN`` stays ignored.  Nested use keeps the outer flag working: the inner handler
    sets both.
    """
    flag = stop if stop is not None else StopFlag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = {}
    for sig in HANDLED:
        old = signal.getsignal(sig)
        if old is signal.SIG_IGN:
            continue
        outer = getattr(old, "__armcosim_flag__", None)

        def handler(signum, frame, outer=outer):
            if signum == signal.SIGINT and flag[0] == signal.SIGINT:
                # second Ctrl-C: do not wait for the communication point (flag[1:] says it was raised)
                flag.append(signum)
                raise Interrupted(signum, "interrupted by a second SIGINT (Ctrl-C), without waiting for the "
                                          "next communication point")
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
