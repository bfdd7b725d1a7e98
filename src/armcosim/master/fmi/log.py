"""FMU log messages routed into Python :mod:`logging`, the last ones kept for error messages.

Every instance the master creates gets a :class:`FmuLog` registered under a
``componentEnvironment`` id (:func:`register`); the one process-wide FMI logger callback
(:func:`make_callbacks`) finds the instance's log by that id and passes the message on to
the logger ``armcosim.fmu.<instance>``.  Messages of unknown instances go to ``armcosim.fmu``.
"""
from __future__ import annotations

import collections
import itertools
import logging
import threading
from ctypes import byref

__all__ = ["LEVELS", "STATUS_NAMES", "FmuLog", "make_callbacks", "register", "unregister"]

#: FMI status codes 0..5 by name.
STATUS_NAMES = ("ok", "warning", "discard", "error", "fatal", "pending")
#: The logging level of a message logged with each status.
LEVELS = (logging.DEBUG, logging.WARNING, logging.WARNING, logging.ERROR, logging.CRITICAL, logging.INFO)


class FmuLog:
    """Messages of one FMU instance: routed to ``logging`` and the last ones kept."""

    def __init__(self, name: str, *, keep: int = 20):
        self.name = name
        self.logger = logging.getLogger(f"armcosim.fmu.{name}")
        self.messages: collections.deque[tuple[int, str, str]] = collections.deque(maxlen=keep)
        self.python_exception: str | None = None

    def add(self, status: int, category: str, text: str) -> None:
        self.messages.append((status, category, text))
        level = LEVELS[status] if 0 <= status < len(LEVELS) else logging.ERROR
        if self.logger.isEnabledFor(level):
            self.logger.log(level, "[%s] %s", STATUS_NAMES[status] if 0 <= status < 6 else status, text)

    def last(self, n: int = 4) -> str:
        """The last ``n`` messages (plus older warnings/errors, up to two), oldest first, as one line."""
        msgs = list(self.messages)
        chosen = msgs[-n:]
        older = [m for m in msgs[:-n] if m[0] >= 1][-2:] if len(msgs) > n else []
        parts = [f"[{STATUS_NAMES[s] if 0 <= s < 6 else s}] {t.strip()}" for s, _, t in older + chosen]
        return " | ".join(p.replace("\n", " ") for p in parts)


_REGISTRY: dict[int, FmuLog] = {}
_REGISTRY_LOCK = threading.Lock()
_ENV_IDS = itertools.count(1)


def register(fmu_log: FmuLog) -> int:
    """Register ``fmu_log``; returns the ``componentEnvironment`` id its FMU's messages carry."""
    env = next(_ENV_IDS)
    with _REGISTRY_LOCK:
        _REGISTRY[env] = fmu_log
    return env


def unregister(env: int) -> None:
    """Forget the log of ``env`` (its messages go to ``armcosim.fmu`` from now on)."""
    with _REGISTRY_LOCK:
        _REGISTRY.pop(env, None)
_unrouted = logging.getLogger("armcosim.fmu")


def _on_fmu_log(env, instance_name, status, category, message) -> None:
    try:
        target = _REGISTRY.get(env or 0)
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        if target is not None:
            target.add(int(status), cat, text)
        else:
            name = instance_name.decode("utf-8", "replace") if instance_name else "?"
            _unrouted.log(LEVELS[status] if 0 <= status < 6 else logging.ERROR, "[%s] %s", name, text)
    except Exception:  # noqa: BLE001 - never raise through a C callback
        pass


def make_callbacks(env: int):
    """FMI 2.0 callbacks whose logger routes the messages of ``env`` to its registered :class:`FmuLog`."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    global _LOGGER_CB, _ALLOC_CB, _FREE_CB
    if _LOGGER_CB is None:
        _LOGGER_CB = fmi2CallbackLoggerTYPE(_on_fmu_log)
        _ALLOC_CB = fmi2CallbackAllocateMemoryTYPE(calloc)
        _FREE_CB = fmi2CallbackFreeMemoryTYPE(free)
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER_CB
    cb.allocateMemory = _ALLOC_CB
    cb.freeMemory = _FREE_CB
    cb.componentEnvironment = env
    # fmpy's native proxy formats printf-style messages, then calls the (single,
    # process-wide) Python logger: re-arming it here keeps it pointing at ours.
    addLoggerProxy(byref(cb))
    return cb


_LOGGER_CB = _ALLOC_CB = _FREE_CB = None
