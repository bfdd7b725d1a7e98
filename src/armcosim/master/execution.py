"""Run a :class:`~armcosim.master.system.System`: instantiate, initialise, step, record, free.

Lifecycle (``with Execution(system) as ex: result = ex.run()``)
----------------------------------------------------------------
1. ``__enter__``: each FMU is extracted (cached per file hash for the process) and
   instantiated with ``fmpy.fmi2.FMU2Slave`` and ``loggingOn=True``; its log
   messages go to the Python logger ``armcosim.fmu.<instance>`` and the last ones
   are kept for error messages.
2. ``run()``: ``fmi2SetupExperiment``; start values of variables with
   ``initial="approx"``; ``fmi2EnterInitializationMode``; the other start values;
   values exchanged along the connections until the connected inputs stop changing
   (at most :data:`MAX_INIT_PASSES` passes); ``fmi2ExitInitializationMode``; the
   exchange again.  Then for ``k = 0 .. n-1``: events of ``t_k``, the algorithm's
   propagation, check that every exchanged real is finite, record (every
   ``output_interval``), observers, then the algorithm's advance to ``t_{k+1}``.
3. ``__exit__``: every instance is terminated (unless it returned error/fatal, for
   which FMI allows only freeing) and freed, on every path out, including
   exceptions and ``KeyboardInterrupt``.

Hot path
--------
Value references are resolved once.  All exchanged values live in one float64
"store" laid out so that each ``fmi2GetReal`` writes straight into it; an
``fmi2SetReal`` whose sources are contiguous in the store reads from it without a
copy.  FMI functions are called through ctypes function objects without
``argtypes`` and with prebuilt ctypes arguments (about 0.25 µs per call instead of
about 0.6 µs through fmpy's wrappers); every status code is checked in
:meth:`Execution._fail` (the one place that maps FMI status to
:class:`~armcosim.errors.StepError`).
"""
from __future__ import annotations

import ctypes
import functools
import logging
import math
import platform as _platform
import sys
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from ctypes import POINTER, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .. import provenance as _provenance
from ..errors import StepError
from ..outputs import OutputError
from ..signals import StopFlag, signal_name
from .algorithms import Op, Plan
from .fastloop import FastLoop, LoopHost
from .fmi import log as fmu_log
from .fmi.binding import TYPE_FUN, CompiledOp, RecordOp, raw_function
from .fmi.cache import extract
from .fmi.log import STATUS_NAMES, FmuLog, make_callbacks
from .fmi.pythonfmu import capture_exceptions, release_state_at_exit, take_exception
from .observers import Observer, ProgressObserver
from .system import System

__all__ = ["Execution", "MAX_INIT_PASSES"]

log = logging.getLogger("armcosim.master")

#: Bound on the passes of the initial exchange (a fixed point is usually reached in
#: ``longest feedthrough chain + 1`` passes).
MAX_INIT_PASSES = 50

# --------------------------------------------------------------------------- runtime component


class _Comp:
    __slots__ = ("info", "index", "name", "fmu", "cc", "env", "log", "state", "unzip", "time", "mult",
                 "fn", "h", "python", "adapter")

    def __init__(self, info, index: int):
        self.info = info
        self.index = index
        self.name = info.name
        self.fmu = None
        self.cc = None
        self.env = 0
        self.log = FmuLog(info.name)
        self.state = "new"  # new, instantiated, initializing, initialized, failed, terminated, freed
        self.unzip: Path | None = None
        self.time = 0.0
        self.mult = info.step_multiple
        self.fn: dict[str, Any] = {}
        self.h = None
        self.python = False
        self.adapter = None  # FMI 3.0 or model exchange: armcosim.master.fmi.kinds adapter


@functools.lru_cache(maxsize=1)
def _armcosim_version() -> str:
    """The installed armcosim version (looked up once per process: ~20 ms the first time)."""
    try:
        from importlib.metadata import version
        return version("armcosim")
    except Exception:  # noqa: BLE001 - metadata is informative only
        return "unknown"


def _chan(info, v: str) -> str:
    """The master's call channel for variable ``v``: FMI 2.0 CS by type; adapters take every
    numeric value as a double through "Real" (they convert to the FMU's own type)."""
    t = info.variables[v].type
    if info.native or t == "String":
        return TYPE_FUN[t]
    return "Real"


@dataclass
class _RunState:
    """What one :meth:`Execution.run` hands from phase to phase."""

    observers: tuple
    every: int
    at_point: tuple
    at_record: tuple
    feeds: tuple
    adaptive: bool
    solving: bool
    plan_for: Callable
    events: dict
    cols: np.ndarray
    t_now: float
    k: int = 0
    written: int = 0                  # rows already streamed to the sink
    fast: Any = None                  # the compiled loop, or None
    error: StepError | None = None
    stopped: "_Stop | None" = None
    interrupted: bool = False
    run_ops: Callable | None = None   # bound by Execution._bind_calls
    propagate: Callable | None = None
    read_extra: Callable | None = None
    point: Callable | None = None
    values: np.ndarray | None = None
    watch: tuple = ()


class _Stop(Exception):
    """A component asked to terminate the simulation (not an error)."""

    def __init__(self, component: str, time: float, step_from: float):
        super().__init__(f"{component} asked to terminate at t = {time:.9g} s")
        self.component = component
        self.time = time
        self.step_from = step_from


class Execution:
    """A running system (context manager).

    Parameters
    ----------
    system : System
        From :func:`armcosim.master.resolve`.
    plan : Plan, optional
        The calls of one communication step; default: ``system.plan`` (its algorithm's).
    observers : sequence of Observer, optional
        Notified at the start, at the communication points (after propagation, with
        read-only values) and at the end (:mod:`armcosim.master.observers`).
    progress : bool or None, optional
        A :class:`~armcosim.master.ProgressObserver` (tqdm bar on stderr): ``True``
        always, ``False`` never, ``None`` (default) only when stderr is a terminal and
        the run is expected to take more than about two seconds.

    Examples
    --------
    >>> with Execution(system) as ex:        # doctest: +SKIP
    ...     result = ex.run()
    """

    def __init__(self, system: System, *, plan: Plan | None = None, observers: Sequence[Observer] = (),
                 progress: bool | None = None, sink=None, stop: list | None = None):
        self.system = system
        self.sink = sink            # a results.ResultsWriter: rows streamed to disk while stepping
        self.stop = stop if stop is not None else StopFlag()   # stop[0] != 0: stop at the next communication point
        self.observers = tuple(observers)
        for o in self.observers:
            if not isinstance(o, Observer):
                raise TypeError(f"observers: expected armcosim.master.Observer instances (subclass it and "
                                f"implement bind, started, stepped or finished), got {type(o).__name__}")
        self.progress = progress
        self.plan = system.plan if plan is None else plan
        self._comps = [_Comp(info, i) for i, info in enumerate(system.components)]
        self._by_name = {c.name: c for c in self._comps}
        self._entered = False
        self._ran = False
        self.result = None
        self._events_applied: list[dict] = []
        self._init_passes = 0
        self._init_converged = True
        self._loop_stats = None         # loops.LoopStats of the communication points (run.json)
        self._init_loop_stats = None    # and of the initial exchange
        self.stepping_loop = "python"   # "compiled" once master/fastloop.py made steps
        self.stepping_loop_reason: str | None = None   # why the Python loop stepped (run.json)
        self._notified: tuple[Observer, ...] = ()   # the observers of run() (with the progress bar)
        self._tk = c_double(system.experiment.start)  # t_k of fmi2DoStep, shared by the compiled step calls
        self._one = c_int(1)

    #: The loop streams rows, checks the stop flag and lets the compiled loop (fastloop.py)
    #: run at most this many communication points at a time.
    CHUNK = 256

    # ------------------------------------------------------------------ lifecycle

    def __enter__(self) -> "Execution":
        if self._entered:
            raise RuntimeError("Execution already entered; create a new Execution for another run")
        self._entered = True
        try:
            for c in self._comps:
                self._instantiate(c)
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.close()
        return False

    def _instantiate(self, c: _Comp) -> None:
        from fmpy.fmi2 import FMU2Slave

        info = c.info
        c.unzip = extract(info.fmu_path, info.sha256)
        c.env = fmu_log.register(c.log)
        if not info.native:
            self._instantiate_adapter(c)
            return
        try:
            c.fmu = FMU2Slave(guid=info.guid, unzipDirectory=str(c.unzip), modelIdentifier=info.model_identifier,
                              instanceName=info.name)
        except Exception as e:  # noqa: BLE001
            raise StepError(f"{info.name}: cannot load the FMU's shared library from {info.fmu_path}: {e}",
                            component=info.name, time=self.system.experiment.start, status="error") from None
        cb = make_callbacks(c.env)
        sys_path_before = list(sys.path)
        try:
            c.fmu.instantiate(callbacks=cb, loggingOn=True)
        except Exception:  # noqa: BLE001 - fmpy raises a bare Exception on NULL
            c.state = "failed"
            c.fmu.freeLibrary()
            c.fmu = None
            raise StepError(self._message(c, f"fmi2Instantiate failed ({info.fmu_path.name}, GUID {info.guid})",
                                          self.system.experiment.start),
                            component=info.name, time=self.system.experiment.start, status="error") from None
        c.state = "instantiated"
        c.cc = c_void_p(c.fmu.component)
        for name in ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean",
                     "fmi2SetBoolean", "fmi2SetString", "fmi2DoStep", "fmi2SetupExperiment",
                     "fmi2EnterInitializationMode", "fmi2ExitInitializationMode"):
            c.fn[name] = raw_function(c.fmu, name)
        if (info.generation_tool or "").startswith("PythonFMU"):
            c.python = capture_exceptions(c.unzip)
            if c.python is True:            # a foreign pythonfmu binary: no loader of ours resets its state
                release_state_at_exit(c.fmu.dll._name)
            # pythonfmu prepends its resources folder to sys.path on every instantiation
            added = [p for p in sys.path if p not in sys_path_before]
            for p in added:
                while sys.path.count(p) > 1:
                    sys.path.remove(p)

    def _instantiate_adapter(self, c: _Comp) -> None:
        """FMI 3.0 (CS or ME) or FMI 2.0 ME: an fmpy FMU object behind a :mod:`.kinds` adapter."""
        from fmpy.fmi2 import FMU2Model
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        from .fmi.kinds import make_adapter

        info = c.info
        t0 = self.system.experiment.start
        v3 = info.fmi_version.startswith("3")
        cls = (FMU3Model if info.interface == "me" else FMU3Slave) if v3 else FMU2Model
        try:
            fmu = cls(guid=info.guid, unzipDirectory=str(c.unzip), modelIdentifier=info.model_identifier,
                      instanceName=info.name)
        except Exception as e:  # noqa: BLE001
            raise StepError(f"{info.name}: cannot load the FMU's shared library from {info.fmu_path}: {e}",
                            component=info.name, time=t0, status="error") from None
        log3 = c.log

        def on_log3(env, status, category, message):
            try:
                log3.add(int(status), category.decode("utf-8", "replace") if category else "",
                         message.decode("utf-8", "replace") if message else "")
            except Exception:  # noqa: BLE001 - never raise through a C callback
                pass
        try:
            if v3 and info.interface == "me":
                fmu.instantiate(loggingOn=True, logMessage=on_log3)
            elif v3:
                fmu.instantiate(loggingOn=True, eventModeUsed=False, earlyReturnAllowed=False, logMessage=on_log3)
            else:
                fmu.instantiate(callbacks=make_callbacks(c.env), loggingOn=True)
        except Exception:  # noqa: BLE001 - fmpy raises a bare Exception on NULL
            c.state = "failed"
            fmu.freeLibrary()
            what = "fmi3Instantiate" + ("ModelExchange" if info.interface == "me" else "CoSimulation") if v3 \
                else "fmi2Instantiate (model exchange)"
            raise StepError(self._message(c, f"{what} failed ({info.fmu_path.name}, GUID {info.guid})", t0),
                            component=info.name, time=t0, status="error") from None
        c.fmu = fmu
        c.state = "instantiated"
        c.adapter = make_adapter(info, fmu)
        c.adapter.stop_flag = self.stop      # read inside the solvers and event loops (a signal ends a long step)
        c.fn = dict(c.adapter.fn)
        c.cc = None

    def close(self) -> None:
        """Terminate and free every instance (idempotent; errors are logged, not raised)."""
        for c in reversed(self._comps):
            if c.fmu is None:
                continue
            native = c.adapter is None
            if c.state in ("initializing", "initialized"):  # not after error/fatal: FMI allows only freeing
                try:
                    if native:
                        st = c.fmu.fmi2Terminate(c.fmu.component)
                        if st > 1:
                            log.warning("%s: fmi2Terminate returned %s", c.name, STATUS_NAMES[st])
                    else:
                        c.adapter.terminate()
                except Exception as e:  # noqa: BLE001
                    log.warning("%s: %s failed: %s", c.name, "fmi2Terminate" if native else "terminate", e)
                c.state = "terminated"
            if c.python is True and c.state == "fatal":
                # pythonfmu 0.7 releases the slave's Python objects when an exception escapes
                # (handle_py_exception -> cleanPyObject) and again in the instance's destructor:
                # fmi2FreeInstance would release them twice and crash the interpreter later, in
                # garbage collection.  Our slaves take one more reference first
                # (armcosim_fmu_support._fmi_entry, docs/pythonfmu-notes.md) and are freed; a
                # foreign pythonfmu FMU's instance is left allocated (a small leak) instead.
                log.debug("%s: not freeing the pythonfmu instance after a Python exception", c.name)
                c.fmu = None
                c.state = "abandoned"
                continue
            try:
                c.fmu.freeInstance() if native else c.adapter.free()
            except Exception as e:  # noqa: BLE001
                log.warning("%s: %s failed: %s", c.name, "fmi2FreeInstance" if native else "freeInstance", e)
            c.fmu = None
            c.state = "freed"
        for c in self._comps:
            fmu_log.unregister(c.env)

    # ------------------------------------------------------------------ errors

    def _message(self, c: _Comp, what: str, t: float, *, hint: str = "") -> str:
        pyexc = take_exception(c.name) if c.python else None
        parts = [f"{c.name}: {what} at t = {t:.9g} s."]
        if pyexc:
            parts.append(f"The Python slave raised {pyexc}.")
        fmu_log = c.log.last()
        parts.append(f"FMU log: {fmu_log}" if fmu_log else "The FMU logged nothing.")
        if c.adapter is not None and c.adapter.last_error:
            parts.append(f"({c.adapter.last_error})")
            c.adapter.last_error = None
        if hint:
            parts.append(hint)
        return " ".join(parts)

    def _fail(self, status: int, ci: int, call: str, variables: Sequence[str], t: float) -> None:
        """Map an FMI status to a warning (logged) or a StepError (raised). The one place that does."""
        c = self._comps[ci]
        if status == 1:
            c.log.logger.warning("%s returned warning at t = %g s: %s", call, t, c.log.last(2))
            return
        name = STATUS_NAMES[status] if 0 <= status < 6 else f"illegal status {status}"
        failure = c.adapter.failure if c.adapter is not None else None
        if failure is not None and status >= 2:
            # model exchange: the FMI call that really failed (fmi2GetDerivatives, ...), or NaN
            # derivatives, or a bound reached, at the time it happened: not the fmi2DoStep it ran in
            c.adapter.failure = None
            c.state = "fatal" if status == 4 else "failed"
            raise StepError(self._message(c, failure.what, failure.time, hint=failure.hint), component=c.name,
                            time=failure.time, status=name, variable=failure.variable)
        hint = ""
        if status == 2 and call.startswith("fmi2DoStep"):
            t_stop = self._terminated_at(c, t)
            if t_stop is not None:
                raise _Stop(c.name, t_stop, t)
            call = call.replace("fmi2DoStep", "fmi3DoStep" if c.info.fmi_version.startswith("3") else "fmi2DoStep")
            hint = ("The FMU discarded the step without asking to terminate (fmi2Terminated is false); the master "
                    "cannot repeat or shorten a step, so this is an error.")
        if status >= 2:
            c.state = "fatal" if status == 4 else "failed"
        var = None
        vtext = ""
        if variables:
            var = variables[0] if len(variables) == 1 else ", ".join(variables)
            vtext = f" ({var})" if len(variables) <= 6 else f" ({', '.join(variables[:6])}, ...)"
        raise StepError(self._message(c, f"{call}{vtext} returned {name}", t, hint=hint), component=c.name, time=t,
                        status=name, variable=var)

    def _terminated_at(self, c: _Comp, t: float) -> float | None:
        """The last successful time if ``c`` asked to terminate (fmi2Terminated / terminateSimulation), else None."""
        if c.adapter is not None:
            return c.adapter.terminated_at
        if (c.info.generation_tool or "").startswith("PythonFMU"):
            # pythonfmu answers fmi2Terminated = true after *every* unsuccessful do_step (its
            # slaves return False on failure), so it cannot ask to terminate distinctly: a
            # discarded step of a pythonfmu FMU stays a failure, with the message it logged
            return None
        from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated
        try:
            if not c.fmu.getBooleanStatus(fmi2Terminated):
                return None
        except Exception:  # noqa: BLE001 - fmi2GetBooleanStatus may itself return discard/error
            return None
        try:
            return float(c.fmu.getRealStatus(fmi2LastSuccessfulTime))
        except Exception:  # noqa: BLE001
            return t

    def _check(self, status: int, ci: int, call: str, t: float, variables: Sequence[str] = ()) -> None:
        if status:
            self._fail(status, ci, call, variables, t)

    # ------------------------------------------------------------------ typed helpers (not hot)

    def _set_values(self, c: _Comp, items: Sequence[tuple[Any, Any]], t: float, what: str) -> None:
        if c.adapter is not None:
            try:
                c.adapter.write_inputs([v.vr for v, _ in items], [x for _, x in items])
            except Exception as e:  # noqa: BLE001 - fmpy raises FMICallException; conversions ValueError
                c.adapter.last_error = str(e)
                st = getattr(e, "status", 3)
                self._fail(st if isinstance(st, int) and st >= 2 else 3, c.index, f"setting {what}",
                           [v.name for v, _ in items], t)
            return
        by_type: dict[str, list] = {}
        for v, value in items:
            by_type.setdefault(TYPE_FUN[v.type], []).append((v, value))
        for typ, lst in by_type.items():
            n = len(lst)
            vr = (c_uint * n)(*[v.vr for v, _ in lst])
            if typ == "Real":
                val = (c_double * n)(*[float(x) for _, x in lst])
            elif typ in ("Integer", "Boolean"):
                val = (c_int * n)(*[int(x) for _, x in lst])
            else:
                val = (c_char_p * n)(*[str(x).encode("utf-8") for _, x in lst])
            st = c.fn[f"fmi2Set{typ}"](c.cc, vr, c_size_t(n), val)
            self._check(st, c.index, f"fmi2Set{typ} of {what}", t, [v.name for v, _ in lst])

    # ------------------------------------------------------------------ compile

    def _layout(self) -> None:
        """Assign store slots: each get op's outputs contiguous, in plan order."""
        slots: dict[tuple[str, str], int] = {}
        gets = [op for op in self.plan.propagate + self.plan.advance if op.kind == "get"]
        for op in gets:
            info = self.system.component(op.component)
            for typ in ("Real", "Integer"):
                for v in op.variables:
                    if _chan(info, v) in ((typ,) if typ == "Real" else ("Integer", "Boolean")):
                        if (op.component, v) not in slots:
                            slots[(op.component, v)] = len(slots)
        self.slots = slots
        self.S = np.zeros(len(slots))
        self._Z = np.zeros(len(slots))
        self._source = self.system.source_of()

    def _compile(self, ops: Sequence[Op]) -> list[CompiledOp]:
        """Ops → :class:`~armcosim.master.fmi.binding.CompiledOp` (one per FMI call) for the hot loop."""
        S = self.S
        base = S.ctypes.data
        out = []
        for op in ops:
            c = self._by_name[op.component]
            info = c.info
            if op.kind == "step":
                # t_k lives in one shared c_double (self._tk), set before each advance
                out.append(CompiledOp(c.index, None, functools.partial(c.fn["fmi2DoStep"], c.cc, self._tk, c.h,
                                                                       self._one), None, "fmi2DoStep", (), True))
                continue
            groups: dict[str, list[str]] = {}
            for v in op.variables:
                groups.setdefault(_chan(info, v), []).append(v)
            for typ, names in groups.items():
                n = len(names)
                vr = (c_uint * n)(*[info.variables[v].vr for v in names])
                nn = c_size_t(n)
                label = f"fmi2{'Get' if op.kind == 'get' else 'Set'}{typ}"
                f = c.fn[label]
                if op.kind == "get":
                    idx = [self.slots[(c.name, v)] for v in names]
                    if typ == "Real":
                        assert idx == list(range(idx[0], idx[0] + n)), "store layout must be contiguous"
                        ptr = ctypes.cast(base + 8 * idx[0], POINTER(c_double))
                        out.append(CompiledOp(c.index, None, functools.partial(f, c.cc, vr, nn, ptr), None, label,
                                    tuple(names), False))
                    else:
                        ibuf = np.zeros(n, dtype=np.int32)
                        ptr = ibuf.ctypes.data_as(POINTER(c_int))
                        ia = np.array(idx)
                        post = functools.partial(S.put, ia, ibuf)
                        out.append(CompiledOp(c.index, None, functools.partial(f, c.cc, vr, nn, ptr), post, label,
                                    tuple(names), False, ibuf))
                else:
                    src = np.array([self.slots[self._source[(c.name, v)]] for v in names], dtype=np.intp)
                    if typ == "Real":
                        if np.array_equal(src, np.arange(src[0], src[0] + n)):
                            ptr = ctypes.cast(base + 8 * int(src[0]), POINTER(c_double))
                            pre = None
                        else:
                            buf = np.zeros(n)
                            ptr = buf.ctypes.data_as(POINTER(c_double))
                            pre = functools.partial(S.take, src, None, buf)
                            out.append(CompiledOp(c.index, pre, functools.partial(f, c.cc, vr, nn, ptr), None, label,
                                        tuple(names), False, buf))
                            continue
                        out.append(CompiledOp(c.index, pre, functools.partial(f, c.cc, vr, nn, ptr), None, label,
                                    tuple(names), False))
                    else:
                        ibuf = np.zeros(n, dtype=np.int32)
                        ptr = ibuf.ctypes.data_as(POINTER(c_int))

                        def pre(src=src, ibuf=ibuf):
                            ibuf[:] = S[src]
                        out.append(CompiledOp(c.index, pre, functools.partial(f, c.cc, vr, nn, ptr), None, label,
                                    tuple(names), False, ibuf))
        return out

    def _extra_columns(self) -> None:
        """Recorded variables that are not exchanged outputs: read at record time into ``E``."""
        extra = [(c, v) for c, v in self.system.columns if (c, v) not in self.slots]
        self.extra_slots = {cv: i for i, cv in enumerate(extra)}
        self.E = np.zeros(len(extra))
        ops = []
        by_comp: dict[str, list[str]] = {}
        for c, v in extra:
            by_comp.setdefault(c, []).append(v)
        base = self.E.ctypes.data
        for cname, names in by_comp.items():
            c = self._by_name[cname]
            groups: dict[str, list[str]] = {}
            for v in names:
                groups.setdefault(_chan(c.info, v), []).append(v)
            for typ, vs in groups.items():
                n = len(vs)
                vr = (c_uint * n)(*[c.info.variables[v].vr for v in vs])
                idx = [self.extra_slots[(cname, v)] for v in vs]
                label = f"fmi2Get{typ}"
                if typ == "Real" and idx == list(range(idx[0], idx[0] + n)):
                    ptr = ctypes.cast(base + 8 * idx[0], POINTER(c_double))
                    ops.append(RecordOp(c.index, functools.partial(c.fn[label], c.cc, vr, c_size_t(n), ptr), None,
                                label, tuple(vs)))
                else:
                    buf = np.zeros(n, dtype=np.float64 if typ == "Real" else np.int32)
                    ptr = buf.ctypes.data_as(POINTER(c_double if typ == "Real" else c_int))
                    ops.append(RecordOp(c.index, functools.partial(c.fn[label], c.cc, vr, c_size_t(n), ptr),
                                functools.partial(self.E.put, np.array(idx), buf), label, tuple(vs), buf))
        self.record_ops = ops

    # ------------------------------------------------------------------ init

    def _full_pass(self, order: Sequence[str], t: float) -> None:
        """Set every connected input from the store, then read every output, component by component."""
        for name in order:
            c = self._by_name[name]
            ins = [lk.target[1] for lk in self.system.links if lk.target[0] == name]
            if ins:
                items = [(c.info.variables[i], self.S[self.slots[self._source[(name, i)]]]) for i in ins]
                self._set_values(c, items, t, "connected inputs")
            self._read_outputs(c, t)

    def _read_outputs(self, c: _Comp, t: float) -> None:
        """Read every exchanged output of ``c`` into the store (typed, not the hot path)."""
        groups: dict[str, list[str]] = {}
        for o in c.info.outputs:
            if (c.name, o) in self.slots:       # the outputs the plan reads (connected or recorded)
                groups.setdefault(_chan(c.info, o), []).append(o)
        for fun, names in groups.items():
            n = len(names)
            vr = (c_uint * n)(*[c.info.variables[v].vr for v in names])
            buf = (c_double * n)() if fun == "Real" else (c_int * n)()
            self._check(c.fn[f"fmi2Get{fun}"](c.cc, vr, c_size_t(n), buf), c.index, f"fmi2Get{fun}", t, names)
            for v, x in zip(names, buf):
                self.S[self.slots[(c.name, v)]] = float(x)

    # ------------------------------------------------------------------ strings (outside the float store)

    def _get_strings(self, c: _Comp, names: Sequence[str], t: float) -> list[str]:
        vrs = [c.info.variables[n].vr for n in names]
        try:
            if c.adapter is not None:
                return [str(x) for x in c.adapter.read(vrs)]
            return [x.decode("utf-8", "replace") if isinstance(x, bytes) else str(x) for x in c.fmu.getString(vrs)]
        except Exception as e:  # noqa: BLE001 - fmpy raises FMICallException
            if c.adapter is not None:
                c.adapter.last_error = str(e)
            st = getattr(e, "status", 3)
            self._fail(st if isinstance(st, int) and st >= 2 else 3, c.index, "fmi2GetString", list(names), t)
            raise  # not reached

    def _string_pass(self, t: float) -> None:
        """Copy every String connection's value from its source to its target."""
        for lk in self.system.string_links:
            src, tgt = self._by_name[lk.source[0]], self._by_name[lk.target[0]]
            value = self._get_strings(src, [lk.source[1]], t)[0]
            self._set_values(tgt, [(tgt.info.variables[lk.target[1]], value)], t, "a connected String input")

    def _string_row(self, t: float) -> tuple[str, ...]:
        by_comp: dict[str, list[str]] = {}
        for cname, v in self.system.string_columns:
            by_comp.setdefault(cname, []).append(v)
        got = {}
        for cname, names in by_comp.items():
            for n, x in zip(names, self._get_strings(self._by_name[cname], names, t)):
                got[(cname, n)] = x
        return tuple(got[cv] for cv in self.system.string_columns)

    def _initialize(self) -> None:
        exp = self.system.experiment
        t0 = exp.start
        for c in self._comps:
            # raw calls return the status (fmpy's wrappers raise a bare FMICallException)
            self._check(c.fn["fmi2SetupExperiment"](c.cc, c_int(0), c_double(0.0), c_double(t0), c_int(1),
                                                    c_double(exp.stop)), c.index, "fmi2SetupExperiment", t0)
            approx = [(v, x) for v, x, _ in c.info.start_values if v.initial == "approx"]
            if approx:
                self._set_values(c, approx, t0, "start values (initial=approx)")
            c.state = "initializing"
            self._check(c.fn["fmi2EnterInitializationMode"](c.cc), c.index,
                        "fmi2EnterInitializationMode", t0)
            exact = [(v, x) for v, x, _ in c.info.start_values if v.initial != "approx"]
            if exact:
                self._set_values(c, exact, t0, "parameters and start values")
        for _what, feed in self._feed_work():      # signal tables: their values at t0, in initialization mode
            feed(0, t0)
        order = self.system.component_order
        self._exchange_until_consistent(order, t0, "in initialization mode")
        for c in self._comps:
            self._check(c.fn["fmi2ExitInitializationMode"](c.cc), c.index,
                        "fmi2ExitInitializationMode", t0)
            c.state = "initialized"
        self._exchange_until_consistent(order, t0, "after initialization")

    def _exchange_until_consistent(self, order: Sequence[str], t0: float, when: str) -> None:
        for p in range(1, MAX_INIT_PASSES + 1):
            before = self.S.copy()
            self._full_pass(order, t0)
            self._string_pass(t0)
            self._init_passes += 1
            if p > 1 and np.array_equal(before, self.S, equal_nan=True):
                return
        if self.plan.loops:         # the passes are a fixed-point iteration of the loops: solve them
            self._solve_initial_loops(order, t0)
            return
        self._init_converged = False
        log.warning("initial exchange %s did not reach a fixed point in %d passes (feedthrough cycle?); "
                    "continuing with the last values", when, MAX_INIT_PASSES)

    def _loop_solver(self, evaluate, stats):
        """A :class:`~.loops.LoopSolver` on the plan's algebraic loops (None without loops)."""
        from .loops import LoopSolver, LoopStats

        loops = self.plan.loops
        if not loops:
            return None
        exp = self.system.experiment
        tear = [cv for lp in loops for cv in lp]
        return LoopSolver(self.S, [self.slots[cv] for cv in tear], [f"{c}.{v}" for c, v in tear], evaluate,
                          tol=exp.loop_tolerance, max_iterations=exp.loop_max_iterations, stats=stats)

    def _solve_initial_loops(self, order: Sequence[str], t0: float) -> None:
        """The initial exchange did not settle and the system has algebraic loops: solve them, one
        evaluation being one pass (a StepError naming the loop if that fails)."""
        from .loops import LoopStats

        exp = self.system.experiment
        if self._init_loop_stats is None:
            self._init_loop_stats = LoopStats(self.plan.loops, exp.loop_tolerance, exp.loop_max_iterations)

        def evaluate(t: float) -> None:
            self._full_pass(order, t)
            self._string_pass(t)
            self._init_passes += 1
        self._loop_solver(evaluate, self._init_loop_stats).solve(t0)

    def _loops_record(self) -> dict | None:
        if not self.plan.loops:
            return None
        from .loops import LoopStats

        exp = self.system.experiment
        stats = self._loop_stats or LoopStats(self.plan.loops, exp.loop_tolerance, exp.loop_max_iterations)
        out = stats.as_dict()
        if not self.plan.propagate:
            out["note"] = (f"under {self.system.algorithm.name} the sweep breaks the loops while stepping; "
                           "only the initial exchange solves them")
        init = self._init_loop_stats
        out["initialization"] = None if init is None else {
            k: init.as_dict()[k] for k in ("points", "iterations", "evaluations", "residual_max")}
        return out

    # ------------------------------------------------------------------ run

    def run(self):
        """Initialise and step to the stop time; return a :class:`~armcosim.results.SimulationResult`.

        The phases: :meth:`_prepare_run` (recorder, plans, events), :meth:`_initialize`,
        :meth:`_bind_calls` (the closures the loops call), :meth:`_first_point` (t_0),
        :meth:`_step_to_stop` (the compiled, Python or adaptive loop) and :meth:`_finish_run`
        (status, result, the error raised).

        Raises
        ------
        StepError
            When an FMU fails or produces a non-finite value; ``err.result`` holds the
            partial result (``partial=True``) up to the last complete communication point.
        """
        if not self._entered or self._ran:
            raise RuntimeError("call run() once, inside 'with Execution(system) as ex:'")
        self._ran = True
        st = self._prepare_run()
        wall0 = _time.perf_counter()
        for o in st.observers:
            o.started(self.system, columns=self._column_names())
        try:
            if self.sink is not None:
                self.sink.start(["time"] + self._column_names() + self._string_column_names(),
                                self._metadata(0.0, "running", None), string_columns=self._string_column_names())
            self._initialize()
            self._bind_calls(st)
            self._first_point(st)
            self._step_to_stop(st)
        except _Stop as e:
            st.stopped = e
            st.t_now = e.time
            try:
                self._final_row(e.time)
            except StepError as e2:
                st.error = e2
        except (StepError, OutputError) as e:
            st.error = e
        except KeyboardInterrupt:
            st.interrupted = True
        return self._finish_run(st, _time.perf_counter() - wall0)

    def _prepare_run(self) -> "_RunState":
        """Before initialisation: the store layout, the recorder, the Python loop's work, the plans, the events."""
        sysm = self.system
        exp = sysm.experiment
        N, every = exp.n_steps, sysm.scenario.output.interval
        self._layout()
        self._extra_columns()
        bar = ProgressObserver.for_run(self.progress)
        observers = self._notified = self.observers + ((bar,) if bar is not None else ())
        slots = MappingProxyType(self.slots)
        for o in observers:
            o.bind(slots)
        rows = N // every + 1 + (1 if N % every else 0)  # the stop time is always recorded
        self._rec = np.zeros((rows, 1 + len(self.S) + len(self.E)))
        self._nrec = 0
        self._srec: list[tuple[str, ...]] = []
        at_point, at_record = self._point_work()
        feeds = self._feed_work()
        self._python_work = tuple(what for what, _ in feeds + at_point + at_record)
        adaptive = sysm.algorithm.name == "adaptive"
        if adaptive:
            self._python_work += ("takes adaptive steps with rollback (master/adaptive.py, master/richardson.py)",)
        solving = bool(self.plan.loops and self.plan.propagate)     # Jacobi: loops solved at every point
        if solving:
            names = "; ".join(", ".join(f"{c}.{v}" for c, v in lp) for lp in self.plan.loops)
            self._python_work += (f"solves the algebraic loop{'s' if len(self.plan.loops) > 1 else ''} over "
                                  f"{names} at every point (master/loops.py)",)
        self._spent = [0.0] * len(self._comps)
        for c in self._comps:
            c.h = c_double(c.mult * exp.step)
        events: dict[int, list] = {}
        for ev in sysm.events:
            events.setdefault(ev.index, []).append(ev)
        return _RunState(observers=observers, every=every, at_point=at_point, at_record=at_record, feeds=feeds,
                         adaptive=adaptive, solving=solving, plan_for=self._plan_cache(), events=events,
                         cols=np.array([0] + self._column_index(), dtype=np.intp), t_now=exp.start)

    def _plan_cache(self):
        """``plan_for(k) -> (propagation ops, advance ops)`` of the components active at point k (multi-rate)."""
        mults = tuple(c.mult for c in self._comps)
        multirate = any(m > 1 for m in mults)
        cache: dict[tuple, tuple[list, list]] = {}

        def plan_for(k: int):
            key = tuple(k % m == 0 for m in mults) if multirate else ()
            p = cache.get(key)
            if p is None:
                active = {c.name for c, a in zip(self._comps, key or [True] * len(self._comps)) if a}
                prop = self._compile([op for op in self.plan.propagate if op.component in active])
                adv = self._compile([op for op in self.plan.advance if op.component in active])
                p = cache[key] = (prop, adv)
            return p
        plan_for.multirate = multirate
        return plan_for

    def _bind_calls(self, st: "_RunState") -> None:
        """After initialisation: ``st.run_ops``, ``st.propagate``, ``st.read_extra`` and ``st.point``, the
        closures every stepping loop calls (locals bound once: they run at every communication point)."""
        sysm = self.system
        exp = sysm.experiment
        N, every = exp.n_steps, st.every
        S, Z, E = self.S, self._Z, self.E
        nS = len(S)
        rec = self._rec
        values = S.view()
        values.flags.writeable = False          # what observers see: read-only
        ZE = np.zeros_like(E)
        rec_ops = self.record_ops
        fail = self._fail
        spent = self._spent
        pc = _time.perf_counter
        comps = self._comps
        at_record = st.at_record

        def run_ops(ops: Sequence[CompiledOp], t: float) -> None:
            """The FMI call of each op at time t: status checked, time charged to its component."""
            t0 = pc()
            for ci, pre, call, post, label, names, is_step, _keep in ops:
                if pre is not None:
                    pre()
                rc = call()
                if rc:
                    if is_step:
                        label = f"fmi2DoStep(t={t:.9g}, h={comps[ci].h.value:.9g})"
                    fail(rc, ci, label, names, t)
                if post is not None:
                    post()
                t1 = pc()
                spent[ci] += t1 - t0
                t0 = t1
        if st.solving:
            from .loops import LoopStats
            self._loop_stats = LoopStats(self.plan.loops, exp.loop_tolerance, exp.loop_max_iterations)
            loop_solver = self._loop_solver(None, self._loop_stats)

            def propagate(ops: Sequence[CompiledOp], t: float) -> None:
                """The propagation, iterated until the algebraic loops are solved (loops.py)."""
                loop_solver.evaluate = functools.partial(run_ops, ops)
                loop_solver.solve(t)
        else:
            propagate = run_ops
        watch = st.watch = tuple((o, max(1, int(o.interval))) for o in st.observers)

        def read_extra(t: float) -> None:
            """Read the recorded variables that are not exchanged outputs into ``E``."""
            for ci, call, post, label, names, _keep in rec_ops:
                rc = call()
                if rc:
                    fail(rc, ci, label, names, t)
                if post is not None:
                    post()

        def point(k: int, t: float, extra: np.ndarray | None = None) -> None:
            """At communication point k, after the propagation: finite check, record, observers.
            ``extra``: the values of ``E`` to record, instead of reading them from the FMUs."""
            if S.dot(Z) != 0.0:
                self._nonfinite(k, t)
            if k % every == 0 or k == N:
                r = self._nrec
                row = rec[r]
                row[0] = t
                row[1:1 + nS] = S
                if rec_ops:
                    if extra is None:
                        read_extra(t)
                    else:
                        E[:] = extra
                    row[1 + nS:] = E
                for _what, work in at_record:
                    work(t)
                self._nrec = r + 1
                if rec_ops and E.dot(ZE) != 0.0:    # the row is kept (as fastloop.c keeps it)
                    self._nonfinite(k, t, extra=True)
            if watch:
                for o, i in watch:
                    if k % i == 0:
                        o.stepped(k, t, values)
        st.run_ops, st.propagate, st.read_extra, st.point, st.values = run_ops, propagate, read_extra, point, values

    def _first_point(self, st: "_RunState") -> None:
        """t_0 (its String values were exchanged by the initialisation): events, signal tables, the
        propagation and the row; then whether the compiled loop can take the event-free stretches."""
        t_start = self.system.experiment.start
        if 0 in st.events:
            self._apply_events(st.events[0], t_start)
        for _what, feed in st.feeds:
            feed(0, t_start)
        prop, _adv = st.plan_for(0)
        st.propagate(prop, t_start)
        st.point(0, t_start)
        if self.stop[0]:
            raise KeyboardInterrupt
        # FMI 2.0 CS FMUs: event-free stretches run in C (fastloop.py; None -> the Python loop, and why;
        # String values are read and recorded by the Python loop only: _point_work, LoopHost.python_work)
        st.fast, self.stepping_loop_reason = FastLoop.create(self._loop_host(), prop, _adv, st.events, self._rec,
                                                             st.every)

    def _step_to_stop(self, st: "_RunState") -> None:
        """From t_0 to the stop time: the adaptive driver, or fixed steps (compiled stretches, the Python loop),
        streaming the rows to the sink in chunks. ``st.k``, ``st.t_now``: how far it got, also on an error."""
        exp = self.system.experiment
        N, h, t_start = exp.n_steps, exp.step, exp.start
        if st.adaptive:
            if exp.extrapolation == "richardson":
                from .richardson import drive
            else:
                from .adaptive import drive
            prop, adv = st.plan_for(0)
            point = st.point

            def point_streamed(k: int, t: float, extra: np.ndarray | None = None) -> None:
                point(k, t, extra)
                self._stream(st)
            drive(self, comps=self._comps, tk=self._tk, apply_events=self._apply_events,
                  started=lambda stats: setattr(self, "_adaptive_stats", stats), propagate=st.propagate,
                  run_ops=st.run_ops, point=point_streamed, prop=prop, adv=adv, events=st.events,
                  at_point=st.at_point, stop=self.stop, read_extra=st.read_extra)
            st.k, st.t_now = N, exp.stop
            return
        plan_for, events, feeds, at_point = st.plan_for, st.events, st.feeds, st.at_point
        run_ops, propagate, point, watch, values = st.run_ops, st.propagate, st.point, st.watch, st.values
        fast, sink, stop, tk = st.fast, self.sink, self.stop, self._tk
        multirate = plan_for.multirate
        prop, adv = plan_for(0)
        chunk = self.CHUNK
        k, t_now = st.k, st.t_now
        try:
            while k < N:
                k_end = min(N, k + chunk)
                while k < k_end:
                    if fast is not None:
                        k = fast.run(k, k_end)
                        t_now = t_start + k * h
                        if k == k_end:       # the C loop made the steps up to k_end: its observers
                            for o, i in watch:
                                if k % i == 0:
                                    o.stepped(k, t_now, values)
                        if stop[0]:
                            raise KeyboardInterrupt
                        if k == k_end:
                            break
                    # advance t_k -> t_{k+1}, then propagate and look at t_{k+1}
                    t_now = t_start + k * h
                    tk.value = t_now
                    run_ops(adv, t_now)
                    k += 1
                    t_now = t_start + k * h
                    if multirate:
                        prop, adv = plan_for(k)
                    if k in events:
                        self._apply_events(events[k], t_now)
                    for _what, feed in feeds:
                        feed(k, t_now)
                    propagate(prop, t_now)
                    for _what, work in at_point:
                        work(t_now)
                    point(k, t_now)
                    if stop[0]:
                        raise KeyboardInterrupt
                if sink is not None:
                    self._stream(st)
        finally:
            st.k, st.t_now = k, t_now

    def _stream(self, st: "_RunState") -> None:
        """Append the rows recorded since the last time to the sink, when it says they are due."""
        sink = self.sink
        if sink is not None and sink.due(self._nrec - st.written):
            sink.append(self._rec[st.written:self._nrec][:, st.cols], self._srec[st.written:self._nrec])
            st.written = self._nrec

    def _finish_run(self, st: "_RunState", wall: float):
        """The run's status, the observers told, the result (partial unless it ended well); raises the
        StepError (with ``.result``) or KeyboardInterrupt the run ended with."""
        from ..results import SimulationResult

        stop, fast, k, t_now, error, interrupted = self.stop, st.fast, st.k, st.t_now, st.error, st.interrupted
        stopped = st.stopped
        hard = len(stop) > 1                    # a second Ctrl-C raised at once (signals.deferred_signals)
        if hard and isinstance(error, StepError):
            error, interrupted = None, True     # it landed inside a slave's step, which then reported failure
        self._reached = self._what_ran(k, t_now, error, stopped, interrupted)
        if fast is not None and fast.used:
            self.stepping_loop = "compiled"
        elif fast is not None and self.stepping_loop_reason is None:
            self.stepping_loop_reason = ("every step of the run was the Python loop's (the compiled loop runs only "
                                         "the stretches between events)" if k else "the run made no step")
        status = "ok" if error is None and not interrupted else ("interrupted" if interrupted else "failed")
        if stopped is not None and status == "ok":
            status = "terminated"
            self._terminated = {"component": stopped.component, "time": stopped.time,
                                "step_from": stopped.step_from}
            log.info("%s asked to terminate at t = %.9g s (step from %.9g s): the run ends there",
                     stopped.component, stopped.time, stopped.step_from)
        for o in st.observers:
            o.finished(status)
        if interrupted:
            why = signal_name(stop[0]) if stop[0] else "the user (KeyboardInterrupt)"
            msg = (f"interrupted by a second SIGINT (Ctrl-C) near t = {t_now:.9g} s, inside a step (it did not "
                   f"wait for the next communication point); the rows recorded before are kept" if hard else
                   f"interrupted by {why} at t = {t_now:.9g} s")
        else:
            msg = None if error is None else str(error)
        result = SimulationResult.from_recording(
            self._rec[:self._nrec], self._column_names(), self._column_index(),
            partial=status not in ("ok", "terminated"), metadata=self._metadata(wall, status, msg), error=msg,
            strings=(self._string_column_names(), self._srec[:self._nrec]))
        self.result = result
        if error is not None:
            error.result = result
            raise error
        if interrupted:
            raise KeyboardInterrupt(msg)
        return result

    def _point_work(self) -> tuple[tuple, tuple]:
        """The Python loop's work at a communication point that is not an FMI call of the compiled plan.

        ``(at_point, at_record)``: ``(what it does, fn(t))`` pairs run after the propagation of each point
        and when a row is recorded.  The compiled loop makes only the plan's calls
        (prop/adv/record ops), so :func:`~armcosim.master.fastloop.why_not` refuses a run that
        has any of these, naming them (``run.json`` ``stepping_loop_reason``).  Work of the Python
        loop outside the plan belongs here, never inline in ``run``.
        """
        at_point, at_record = [], []
        if self.system.string_links:
            links = ", ".join(f"{s[0]}.{s[1]} -> {t[0]}.{t[1]}" for s, t in
                              ((lk.source, lk.target) for lk in self.system.string_links))
            at_point.append((f"copies the String connections ({links})", self._string_pass))
        if self.system.string_columns:
            at_record.append((f"reads the recorded String variables ({', '.join(self._string_column_names())})",
                              lambda t: self._srec.append(self._string_row(t))))
        return tuple(at_point), tuple(at_record)

    #: Communication points whose signal-table values are computed at once (numpy), per table.
    FEED_BLOCK = 4096

    def _feed_work(self) -> tuple:
        """``(what, fn(k, t))`` per signal table: sets its component's inputs at point ``k`` (before the
        propagation, as an event is applied), in blocks of :attr:`FEED_BLOCK` points sampled at once."""
        from ..scenario.signal_table import sample

        exp = self.system.experiment
        tol = 1e-9 * exp.step
        out = []
        for ri in self.system.inputs:
            c = self._by_name[ri.component]
            what = f"sets {ri.component}'s inputs from {Path(ri.source).name} at every step"
            out.append((what, self._feeder(c, ri, exp, tol, sample)))
        return tuple(out)

    def _feeder(self, c: _Comp, ri, exp, tol: float, sample):
        block = {"k0": 0, "k1": 0, "rows": None}
        variables = ri.variables
        if c.adapter is None:        # FMI 2.0 co-simulation: one fmi2Set<Type> call per type, buffers reused
            groups = []
            for typ in dict.fromkeys(TYPE_FUN[v.type] for v in variables):
                idx = np.array([j for j, v in enumerate(variables) if TYPE_FUN[v.type] == typ], dtype=np.intp)
                n = len(idx)
                ctype = c_double if typ == "Real" else c_int
                buf = (ctype * n)()
                vr = (c_uint * n)(*[variables[j].vr for j in idx])
                groups.append((c.fn[f"fmi2Set{typ}"], vr, c_size_t(n), buf, np.ctypeslib.as_array(buf), idx,
                               f"fmi2Set{typ} of {ri.origin}", [variables[j].name for j in idx]))

        def rows_at(k: int):
            if not block["k0"] <= k < block["k1"]:
                k1 = min(exp.n_steps + 1, k + self.FEED_BLOCK)
                block["rows"] = sample(ri.table, ri.linear, exp.start + np.arange(k, k1) * exp.step, tol)
                block["k0"], block["k1"] = k, k1
            return block["rows"][k - block["k0"]]

        if c.adapter is None:
            cc, check = c.cc, self._check
            if len(groups) == 1:             # the common case, in as few Python operations as it takes
                fn, vr, n, buf, view, idx, label, names = groups[0]
                whole = len(idx) == len(variables)

                def feed(k: int, t: float) -> None:
                    row = rows_at(k)
                    view[:] = row if whole else row[idx]
                    st = fn(cc, vr, n, buf)
                    if st:
                        check(st, c.index, label, t, names)
                return feed

            def feed(k: int, t: float) -> None:
                row = rows_at(k)
                for fn, vr, n, buf, view, idx, label, names in groups:
                    view[:] = row[idx]
                    st = fn(cc, vr, n, buf)
                    if st:
                        check(st, c.index, label, t, names)
        else:
            kinds = [float if v.type == "Real" else (bool if v.type == "Boolean" else int) for v in variables]

            def feed(k: int, t: float) -> None:
                row = rows_at(k)
                self._set_values(c, [(v, f(x)) for v, f, x in zip(variables, kinds, row.tolist())], t, ri.origin)
        return feed

    def _what_ran(self, k: int, t_now: float, error, stopped, interrupted: bool) -> dict:
        """``steps_taken`` (complete communication steps) and ``time_reached`` (s) of the run that ended.

        ``k`` is the loop's count; after a failure in the compiled loop it may lag, so the last
        recorded row (always a complete communication point) is taken when it is later."""
        exp = self.system.experiment
        if self._nrec:
            # (a terminated run's last row is at its last successful time, inside a step: not counted)
            k = max(k, int(math.floor((self._rec[self._nrec - 1, 0] - exp.start) / exp.step + 1e-9)))
        k = min(k, exp.n_steps)
        t = exp.start + k * exp.step
        if stopped is not None:
            t = stopped.time
        elif error is not None and getattr(error, "time", None) is not None:
            t = max(t, float(error.time))
        return {"steps_taken": k, "time_reached": t}

    def _final_row(self, t: float) -> None:
        """After a request to terminate: read every component's outputs and record the row at ``t``."""
        for c in self._comps:
            if c.state in ("initialized",):
                self._read_outputs(c, t)
        for ci, call, post, label, names, *_ in self.record_ops:
            st = call()
            if st:
                self._fail(st, ci, label, names, t)
            if post is not None:
                post()
        if self._nrec < len(self._rec):
            row = self._rec[self._nrec]
            row[0] = t
            row[1:1 + len(self.S)] = self.S
            row[1 + len(self.S):] = self.E
            if self.system.string_columns:
                self._srec.append(self._string_row(t))
            self._nrec += 1

    def _string_column_names(self) -> list[str]:
        return [f"{c}.{v}" for c, v in self.system.string_columns]

    def _loop_host(self) -> LoopHost:
        """What the compiled loop (master/fastloop.py) gets of this run, after ``run()`` laid it out."""
        def set_rows(n: int) -> None:
            self._nrec = n
        return LoopHost(components=tuple(self._comps), store=self.S, extra=self.E, record_ops=tuple(self.record_ops),
                        python_work=self._python_work, observers=self._notified, chunk=self.CHUNK, experiment=self.system.experiment,
                        spent=self._spent, fail=self._fail, nonfinite=self._nonfinite,
                        rows=lambda: self._nrec, set_rows=set_rows, stop_flag=getattr(self.stop, "c_flag", None))

    def _nonfinite(self, k: int, t: float, *, extra: bool = False) -> None:
        """Raise StepError for the first non-finite exchanged (or recorded) value; keep its row."""
        arr = self.E if extra else self.S
        slots = self.extra_slots if extra else self.slots
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        cname, var = next(cv for cv, i in slots.items() if i == bad)
        c = self._by_name[cname]
        if not extra and self._nrec < len(self._rec):  # keep the offending row so the user sees it
            row = self._rec[self._nrec]
            row[0] = t
            row[1:1 + len(self.S)] = self.S
            row[1 + len(self.S):] = np.nan
            self._nrec += 1
        raise StepError(self._message(c, f"output {var} is {float(arr[bad])!r} (non-finite)", t,
                                      hint="The run stops at the first non-finite value."),
                        component=cname, time=t, status="non-finite", variable=var)

    def _apply_events(self, evs, t: float) -> None:
        for ev in evs:
            by_comp: dict[str, list] = {}
            for cname, v, value in ev.settings:
                by_comp.setdefault(cname, []).append((v, value))
            for cname, items in by_comp.items():
                self._set_values(self._by_name[cname], items, t, f"event {ev.origin}")
            self._events_applied.append({"time": t, "index": ev.index, "origin": ev.origin,
                                         "set": {f"{c}.{v.name}": x for c, v, x in ev.settings}})
            log.info("t = %g s: %s applied: %s", t, ev.origin,
                     ", ".join(f"{c}.{v.name} = {x!r}" for c, v, x in ev.settings))

    # ------------------------------------------------------------------ results

    def _column_names(self) -> list[str]:
        return [f"{c}.{v}" for c, v in self.system.columns]

    def _column_index(self) -> list[int]:
        nS = len(self.slots)
        out = []
        for cv in self.system.columns:
            if cv in self.slots:
                out.append(1 + self.slots[cv])
            else:
                out.append(1 + nS + self.extra_slots[cv])
        return out

    def _metadata(self, wall: float, status: str, message: str | None) -> dict:
        import fmpy
        sysm = self.system
        sc = sysm.scenario
        exp = sysm.experiment
        arm_version = _armcosim_version()
        spent = sum(self._spent)
        return {
            "scenario": {"path": str(sc.path), "sha256": sc.sha256, "description": sc.description},
            "overrides": _jsonable(dict(sc.overrides)),
            "metadata": _jsonable(sc.metadata),
            "components": {
                c.name: {"fmu": str(c.info.fmu_path), "sha256": c.info.sha256, "guid": c.info.guid,
                         "modelName": c.info.model_name, "generationTool": c.info.generation_tool,
                         "fmiVersion": c.info.fmi_version,
                         "interface": "model-exchange" if c.info.interface == "me" else "co-simulation",
                         "step_multiple": c.mult, "time_s": self._spent[c.index]}
                for c in self._comps},
            "versions": {**_provenance.library_versions(), "armcosim": arm_version,
                         "fmpy": getattr(fmpy, "__version__", "unknown"), "numpy": np.__version__,
                         "python": _platform.python_version()},
            "experiment": {"algorithm": sysm.algorithm.name, "start": exp.start, "stop": exp.stop, "step": exp.step,
                           "n_steps": exp.n_steps, "output_interval_steps": sc.output.interval,
                           "order": list(sysm.component_order)},
            "plan": {"propagate": [f"{o.kind} {o.component}" for o in self.plan.propagate],
                     "advance": [f"{o.kind} {o.component}" for o in self.plan.advance]},
            "initialization": {"passes": self._init_passes, "converged": self._init_converged},
            "algebraic_loops": self._loops_record(),
            "adaptive": (lambda a: None if a is None else a.as_dict())(getattr(self, "_adaptive_stats", None)),
            "stepping_loop": self.stepping_loop,
            "stepping_loop_reason": self.stepping_loop_reason,
            "wall_time_s": wall,
            "component_time_s": spent,
            "master_time_s": max(0.0, wall - spent),
            "events_applied": self._events_applied,
            "terminated": getattr(self, "_terminated", None),
            **getattr(self, "_reached", {"steps_taken": 0, "time_reached": exp.start}),
            "model_exchange": {c.name: {"method": c.adapter.method, "rtol": c.adapter.rtol, "atol": c.adapter.atol,
                                        "max_step": c.adapter.max_step, **c.adapter.stats}
                               for c in self._comps if c.adapter is not None and c.info.interface == "me"},
            "partial": status not in ("ok", "terminated"),
            "status": status,
            "error": message,
            "columns": ["time"] + self._column_names() + self._string_column_names(),
            "unfed_inputs": [u.as_dict() for u in sysm.unfed],
            "input_tables": [{"component": ri.component, "source": ri.source, "origin": ri.origin,
                              "inputs": [v.name for v in ri.variables], "rows": int(ri.table.time.size),
                              "interpolation": ri.interpolation} for ri in sysm.inputs],
            "parameter_connections": [{"from": ".".join(lk.source), "to": ".".join(lk.target)}
                                      for lk in sysm.parameter_links],
            **_provenance.run_record(sysm),
        }


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict) or hasattr(obj, "items"):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj
