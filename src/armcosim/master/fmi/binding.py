"""The ctypes binding of the master's hot path: raw FMI 2.0 functions, called with prebuilt arguments.

Calling a ctypes function object without ``argtypes`` with prebuilt ctypes arguments costs
about 0.25 µs per call, against about 0.6 µs through fmpy's wrappers; the caller checks
every returned status (:meth:`armcosim.master.Execution._fail` maps it to an exception).
"""
from __future__ import annotations

from ctypes import c_int

__all__ = ["TYPE_FUN", "raw_function"]


def raw_function(fmu, name: str):
    """``fmu``'s C function ``name`` as a ctypes function returning the status, without argtypes."""
    f = fmu.dll[name]  # a new function object, so fmpy's own (with argtypes) is untouched
    f.restype = c_int
    f.argtypes = None
    return f


#: modelDescription type -> the FMI 2.0 function family that gets/sets it.
TYPE_FUN = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean", "String": "String"}
