"""The FMI layer under the master.

- :mod:`.binding`: raw ctypes FMI functions for the hot path and the type -> function map;
- :mod:`.log`: FMU log messages routed into :mod:`logging` (one process-wide callback);
- :mod:`.cache`: each FMU extracted once per process;
- :mod:`.pythonfmu`: compatibility with pythonfmu slaves (exception text), version-guarded;
- :mod:`.hostenv`: the environment a non-Python host needs for pythonfmu FMUs.
"""

__all__: list[str] = []   # a package of modules; import them by name
