"""The ctypes binding of the master's hot path: raw FMI 2.0 functions, called with prebuilt arguments.

Calling a ctypes function object without ``argtypes`` with prebuilt ctypes arguments costs
about 0.25 µs per call, against about 0.6 µs through fmpy's wrappers; the caller checks
every returned status (:meth:`armcosim.master.Execution._fail` maps it to an exception).
"""
from __future__ import annotations

from collections.abc import Callable
from ctypes import c_int
from typing import Any, NamedTuple

__all__ = ["TYPE_FUN", "CompiledOp", "RecordOp", "raw_function"]


def raw_function(fmu, name: str):
    """``fmu``'s C function ``name`` as a ctypes function returning the status, without argtypes."""
    f = fmu.dll[name]  # a new function object, so fmpy's own (with argtypes) is untouched
    f.restype = c_int
    f.argtypes = None
    return f


#: modelDescription type -> the FMI 2.0 function family that gets/sets it.
TYPE_FUN = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean", "String": "String"}


class CompiledOp(NamedTuple):
    """One FMI call of the master's hot loop, with every argument prebuilt.

    Attributes
    ----------
    ci : int
        Index of the component the call goes to.
    pre : callable or None
        Gathers the values to set into ``keep`` before the call (inputs whose sources are not
        contiguous in the store).
    call : callable or None
        ``call() -> status``: the raw FMI function with its ctypes arguments bound (``None``
        for ``fmi2DoStep``, which the loop calls with the current time).
    post : callable or None
        Scatters what the call got into the store (integers and booleans).
    label : str
        The FMI function's name, for messages.
    names : tuple of str
        The variables the call gets or sets, for messages.
    is_step : bool
        ``fmi2DoStep`` (its message names t and h).
    keep : object
        A buffer the call's pointers refer to (kept alive), or ``None``.
    """

    ci: int
    pre: Callable[[], Any] | None
    call: Callable[[], int] | None
    post: Callable[[], Any] | None
    label: str
    names: tuple[str, ...]
    is_step: bool
    keep: Any = None


class RecordOp(NamedTuple):
    """A get call made only when a row is recorded (recorded variables that are not exchanged)."""

    ci: int
    call: Callable[[], int]
    post: Callable[[], Any] | None
    label: str
    names: tuple[str, ...]
    keep: Any = None
