"""Compatibility with pythonfmu slaves running in this interpreter (pythonfmu 0.7).

pythonfmu 0.7 reports an exception raised in a slave's FMI method only as ``fmi2Fatal``
with "unknown error"; :func:`capture_exceptions` wraps the slave class's methods so the
exception's text reaches the master's error message (:func:`take_exception`).  The wrapping
relies on pythonfmu internals (the slave class has ``_get_log_queue``; the module named in
``resources/slavemodule.txt`` is in ``sys.modules``), so it is applied only for the pythonfmu
versions in :data:`TESTED_VERSIONS`; with another version the slaves run unwrapped (their
exceptions then reach the user only as the FMU's status) and one warning says so.
"""
from __future__ import annotations

import functools
import logging
import sys
import traceback
from pathlib import Path

__all__ = ["TESTED_VERSIONS", "capture_exceptions", "release_state_at_exit", "take_exception"]

#: pythonfmu version prefixes whose slave classes the wrapping was checked against.
TESTED_VERSIONS = ("0.7.",)

_log = logging.getLogger("armcosim.master")
_warned: set[str] = set()


def _version_tested() -> bool:
    """True if the pythonfmu running the slaves is one of :data:`TESTED_VERSIONS` (warns once if not)."""
    version = str(getattr(sys.modules.get("pythonfmu"), "__version__", "unknown"))
    if version.startswith(TESTED_VERSIONS):
        return True
    if version not in _warned:
        _warned.add(version)
        _log.warning("pythonfmu %s is not one of the tested versions %s: a slave's Python exception will "
                     "reach the master only as the FMU's error status", version, ", ".join(TESTED_VERSIONS))
    return False


_PY_EXC: dict[str, str] = {}
_WRAPPED_METHODS = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode", "do_step",
                    "terminate", "get_real", "set_real", "get_integer", "set_integer", "get_boolean",
                    "set_boolean", "get_string", "set_string")


def _describe_exception(e: BaseException) -> str:
    tb = traceback.extract_tb(e.__traceback__)
    where = ""
    if tb:
        fr = tb[-1]
        where = f" (in {Path(fr.filename).name} line {fr.lineno}, {fr.name})"
    return f"{type(e).__name__}: {e}{where}"


def capture_exceptions(unzip: Path) -> bool | str:
    """Wrap the slave class's FMI methods so an exception's text reaches the master.

    Returns False if the slave class was not found, ``"exception-safe"`` if it is one of
    ours (``DeclaringSlave.armcosim_exception_safe``: an escaped exception leaves the
    instance safe to free), True otherwise.

    pythonfmu 0.7 reports an exception raised in ``do_step`` (and the other FMI
    methods) only as ``fmi2Fatal`` with "Fatal py exception encountered ...
    unknown error": the exception text is lost.  The slave runs in this
    interpreter, so after instantiation the master wraps the class's methods (once
    per class; the wrapper records the text and re-raises, behaviour unchanged).
    """
    try:
        modname = (unzip / "resources" / "slavemodule.txt").read_text().strip()
    except OSError:
        return False
    mod = sys.modules.get(modname)
    if mod is None:
        return False
    # our FMUs' entry module re-exports the slave class from the module named here
    own = {modname, getattr(mod, "__armcosim_impl__", modname)}
    found = False
    for obj in list(vars(mod).values()):
        if not (isinstance(obj, type) and hasattr(obj, "do_step") and hasattr(obj, "_get_log_queue")):
            continue
        if obj.__module__ not in own:
            continue
        found = "exception-safe" if getattr(obj, "armcosim_exception_safe", False) else True
        if obj.__dict__.get("__armcosim_wrapped__") or not _version_tested():
            continue
        for meth in _WRAPPED_METHODS:
            fn = getattr(obj, meth, None)
            if fn is None:
                continue
            setattr(obj, meth, _wrap_method(fn))
        obj.__armcosim_wrapped__ = True
    return found


def _wrap_method(fn):
    @functools.wraps(fn)
    def wrapper(self, *args, **kwargs):
        try:
            return fn(self, *args, **kwargs)
        except BaseException as e:  # noqa: BLE001 - recorded then re-raised unchanged
            _PY_EXC[str(getattr(self, "instance_name", "?"))] = _describe_exception(e)
            raise
    return wrapper


def take_exception(instance_name: str) -> str | None:
    """The text of the last exception a slave instance raised (once; ``None`` if none)."""
    return _PY_EXC.pop(instance_name, None)


_RELEASED: dict[str, object] = {}


def release_state_at_exit(library_path: str) -> bool:
    """Reset pythonfmu's ``PyState`` of a foreign pythonfmu binary before the process exits.

    pythonfmu 0.7 keeps its ``PyState`` in a namespace-scope ``std::shared_ptr`` and resets it
    again from its library destructor (``onLibraryUnload``): at exit the C++ static destructor
    frees it first, the second reset then writes into freed memory, which glibc reports now
    and then as "corrupted double-linked list" (exit code 134) after everything else finished
    (docs/pythonfmu-notes.md, row 8). Our own FMUs' loader calls pythonfmu's exported
    ``finalizePythonInterpreter()`` itself before either runs; an FMU built by plain
    ``pythonfmu build`` has no loader, so the master does it: from a Python ``atexit`` handler
    (it runs in ``Py_FinalizeEx``, before the C library's exit handlers and destructors), once
    per library, with the library pinned (one more ``dlopen``) so it is still mapped then. In
    a Python host the ``PyState`` owns nothing (the host's interpreter was running already),
    so the reset only joins pythonfmu's idle worker thread. Returns whether it was registered
    (False when the binary exports no such function)."""
    if library_path in _RELEASED:
        return True
    import atexit
    import ctypes
    try:
        lib = ctypes.CDLL(library_path)
        reset = lib.finalizePythonInterpreter
    except (OSError, AttributeError):
        return False
    reset.restype = None
    reset.argtypes = []
    _RELEASED[library_path] = lib            # pinned for the life of the process
    atexit.register(reset)
    return True

