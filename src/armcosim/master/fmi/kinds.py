"""Components that are not FMI 2.0 co-simulation FMUs, behind the calls the master makes.

The master's hot loop calls, for every component, ``fn["fmi2GetReal"](cc, vr, n, values)``,
``fn["fmi2SetReal"](...)`` and ``fn["fmi2DoStep"](cc, t, h, flag)`` with ctypes arguments and
checks the returned status.  For an FMI 2.0 co-simulation FMU these are the FMU's own C
functions.  For the other kinds an adapter here provides Python callables with the same
signatures:

``Fmi3CoSimulation``
    an FMI 3.0 co-simulation FMU (basic co-simulation: no event mode, no clocks).  Every
    numeric element goes through the master's float64 channel; the adapter converts to
    and from the FMI 3.0 type (Float32, Int8..UInt64, Boolean, Enumeration) and gathers
    array elements (``u[2]`` is element 2 of the array variable ``u``).
``ModelExchange``
    an FMI 2.0 or 3.0 model-exchange FMU, integrated by the master over each
    communication step with the component's own solver (CVode from fmpy's SUNDIALS, or a
    scipy ``solve_ivp`` method), inputs held over the step, handling time events (the
    FMU's next event time), state events (sign changes of the event indicators) and step
    events (``completedIntegratorStep``), as :func:`fmpy.simulation.simulateME` does.

A model-exchange integration is bounded (``[components.NAME.solver]``, docs/scenario-format.md):
at most ``max_event_iterations`` discrete-state updates per event (default
:data:`MAX_EVENT_ITERATIONS`), at most ``max_events_per_step`` events in one communication step
(default :data:`MAX_EVENTS_PER_STEP`: Zeno behaviour stops the run), CVode's
:data:`CVODE_MAX_STEPS` internal steps per interval (scipy: :data:`SCIPY_MAX_EVALUATIONS`
evaluations of the derivatives), and 100 events in a row without time advancing.  Every
solver callback and event loop reads the master's stop flag
(:attr:`Adapter.stop_flag`, set by SIGINT/SIGTERM, :mod:`armcosim.signals`) and raises
``KeyboardInterrupt`` outside the solver when it is set, so a signal ends even a run stuck
inside one communication step.  A failure inside the integration is a :class:`SolverFailure`
naming the FMI call that failed (``fmi2GetDerivatives``, ...) or the non-finite derivatives
and their states; exceptions in CVode's callbacks are caught there, CVode is stopped (its
callback returns -1) and the exception is raised again outside it.

Both report a request to terminate (FMI 3.0 ``terminateSimulation``, ME
``terminateSimulation`` in an event update or completed step) as status 2 (discard) from
``fmi2DoStep`` with :attr:`Adapter.terminated_at` set; the master then ends the run cleanly.

Value references seen by the master (``VariableInfo.vr``) are indices into the adapter's
element table ``info.elements``: ``k -> (type, value reference, offset, size)``, where
``type`` is the FMI type name of the FMU's own standard ("Real" or "Float64", ...).
"""
from __future__ import annotations

import ctypes
import math
from collections.abc import Callable, Sequence
from ctypes import POINTER, byref, c_double
from typing import Any

import numpy as np

__all__ = ["Adapter", "CVODE_MAX_STEPS", "Fmi3CoSimulation", "MAX_EVENTS_PER_STEP", "MAX_EVENT_ITERATIONS",
           "ModelExchange", "SCIPY_MAX_EVALUATIONS", "SOLVERS", "SolverFailure", "make_adapter"]

#: Solver names accepted in ``[components.X.solver] method``.
SOLVERS = ("cvode", "scipy-RK45", "scipy-DOP853", "scipy-Radau", "scipy-BDF", "scipy-LSODA")

_F3_GET = {"Float64": "getFloat64", "Float32": "getFloat32", "Int8": "getInt8", "UInt8": "getUInt8",
           "Int16": "getInt16", "UInt16": "getUInt16", "Int32": "getInt32", "UInt32": "getUInt32",
           "Int64": "getInt64", "UInt64": "getUInt64", "Boolean": "getBoolean", "String": "getString",
           "Enumeration": "getInt64"}
_F3_SET = {k: "s" + v[1:] for k, v in _F3_GET.items()}
_F2_GET = {"Real": "getReal", "Integer": "getInteger", "Enumeration": "getInteger", "Boolean": "getBoolean",
           "String": "getString"}
_F2_SET = {k: "s" + v[1:] for k, v in _F2_GET.items()}
_FLOATS = ("Real", "Float64", "Float32")
_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")

#: Default bound on the discrete-state updates of one event (``max_event_iterations``).
MAX_EVENT_ITERATIONS = 1000
#: Default bound on the events of one communication step (``max_events_per_step``).
MAX_EVENTS_PER_STEP = 1000
#: CVode's internal steps per interval before it gives up (its ``mxstep``).
CVODE_MAX_STEPS = 100000
#: Evaluations of the derivatives a scipy method may make in one interval (CVode's bound, times the
#: 12 stages of DOP853) before the run stops for want of progress.
SCIPY_MAX_EVALUATIONS = 12 * CVODE_MAX_STEPS
#: Right-hand sides with non-finite derivatives CVode may retry (with a smaller step) in one interval.
NONFINITE_RETRIES = 50
#: Events in a row without time advancing before the run stops.
MAX_EVENTS_WITHOUT_PROGRESS = 100


class SolverFailure(Exception):
    """A model-exchange integration failed inside one communication step.

    Parameters
    ----------
    what : str
        What failed, as the start of the master's message (``"fmi2GetDerivatives returned
        error"``, ``"NaN in the derivatives of v"``).
    time : float
        Simulation time (s) of the failing call.
    status : int
        FMI status for the master (3 error, 4 fatal).
    variable : str or None
        The state(s) concerned.
    hint : str
        What to do, or more of what happened.
    """

    def __init__(self, what: str, *, time: float, status: int = 3, variable: str | None = None, hint: str = ""):
        super().__init__(what)
        self.what, self.time, self.status, self.variable, self.hint = what, float(time), status, variable, hint


def _status_of(exc: BaseException) -> int:
    st = getattr(exc, "status", None)
    return int(st) if isinstance(st, int) and st >= 2 else 3


class _Terminated(Exception):
    """Raised inside an adapter when the FMU asks to terminate."""


class Adapter:
    """Common part: typed access through fmpy's wrappers, element gathering, the ``fn`` table.

    Parameters
    ----------
    info : ComponentInfo
        With ``elements`` (see module docstring) and ``fmi_version``.
    fmu : fmpy FMU object (instantiated)
    """

    #: FMI 3.0 needs ``nValues`` in the getters; FMI 2.0 does not.
    def __init__(self, info, fmu):
        self.info = info
        self.fmu = fmu
        self.v3 = info.fmi_version.startswith("3")
        self.terminated_at: float | None = None
        self.t0 = 0.0
        self.stop = math.inf
        self.tolerance: float | None = None
        self._plans: dict[int, tuple] = {}
        self.fn: dict[str, Callable[..., int]] = {
            "fmi2GetReal": self._get_numeric, "fmi2SetReal": self._set_numeric,
            "fmi2GetInteger": self._get_numeric, "fmi2SetInteger": self._set_numeric,
            "fmi2GetBoolean": self._get_numeric, "fmi2SetBoolean": self._set_numeric,
            "fmi2SetString": self._set_string_raw,
            "fmi2SetupExperiment": self._setup, "fmi2EnterInitializationMode": self._enter_init,
            "fmi2ExitInitializationMode": self._exit_init, "fmi2DoStep": self._do_step,
        }
        self.last_error: str | None = None
        #: A failure with more to say than a status (model exchange): read and cleared by the master.
        self.failure: SolverFailure | None = None
        #: The master's stop flag (``stop[0] != 0``: SIGINT/SIGTERM received), read inside long loops.
        self.stop_flag: list = [0]

    def check_stop(self) -> None:
        """Raise ``KeyboardInterrupt`` when the master's stop flag is set."""
        if self.stop_flag[0]:
            raise KeyboardInterrupt

    # ---------------------------------------------------------------- typed access
    def get(self, typ: str, vrs: Sequence[int], n: int) -> list:
        if self.v3:
            return getattr(self.fmu, _F3_GET[typ])(list(vrs), n)
        return getattr(self.fmu, _F2_GET[typ])(list(vrs))

    def set(self, typ: str, vrs: Sequence[int], values: Sequence) -> None:
        if self.v3:
            getattr(self.fmu, _F3_SET[typ])(list(vrs), list(values))
        else:
            getattr(self.fmu, _F2_SET[typ])(list(vrs), list(values))

    def _groups(self, ks: Sequence[int]):
        """Group element indices by (type, value reference): [(type, [vr...], nvalues, positions)]."""
        by_type: dict[str, list] = {}
        for pos, k in enumerate(ks):
            typ, vr, off, size = self.info.elements[k]
            by_type.setdefault(typ, []).append((pos, vr, off, size))
        out = []
        for typ, items in by_type.items():
            vrs, starts, total = [], {}, 0
            for _, vr, _, size in items:
                if vr not in starts:
                    starts[vr] = total
                    vrs.append(vr)
                    total += size
            picks = np.array([starts[vr] + off for _, vr, off, _ in items], dtype=np.intp)
            positions = np.array([p for p, *_ in items], dtype=np.intp)
            whole = all(size == 1 for *_, size in items)
            out.append((typ, vrs, total, picks, positions, whole))
        return out

    def read(self, ks: Sequence[int], groups=None) -> list:
        """Values of elements ``ks`` (Python objects: float, int, bool, str)."""
        out: list[Any] = [None] * len(ks)
        for typ, vrs, total, picks, positions, _ in (groups or self._groups(ks)):
            vals = self.get(typ, vrs, total)
            for p, i in zip(positions, picks):
                out[p] = vals[i]
        return out

    def write(self, ks: Sequence[int], values: Sequence, groups=None) -> None:
        """Set elements ``ks``; an array variable is written whole (its other elements read first)."""
        for typ, vrs, total, picks, positions, whole in (groups or self._groups(ks)):
            if whole:
                cur: list = [None] * total
            else:
                cur = list(self.get(typ, vrs, total))
            for p, i in zip(positions, picks):
                cur[i] = _convert(typ, values[p])
            self.set(typ, vrs, cur)

    # ---------------------------------------------------------------- master-facing calls
    def _plan(self, vr_array) -> tuple:
        key = ctypes.addressof(vr_array)
        plan = self._plans.get(key)
        if plan is None:
            ks = list(vr_array)
            plan = self._plans[key] = (vr_array, ks, self._groups(ks))
        return plan

    def _get_numeric(self, cc, vr_array, nn, ptr) -> int:
        _, ks, groups = self._plan(vr_array)
        try:
            vals = self.read(ks, groups)
        except Exception as e:  # noqa: BLE001 - fmpy raises FMICallException
            return self._error(e)
        out = ctypes.cast(ptr, POINTER(c_double))
        for i, x in enumerate(vals):
            out[i] = float(x)
        return 0

    def _set_numeric(self, cc, vr_array, nn, ptr) -> int:
        _, ks, _ = self._plan(vr_array)
        src = ctypes.cast(ptr, POINTER(c_double))
        try:
            self.write_inputs(ks, [src[i] for i in range(len(ks))])
        except Exception as e:  # noqa: BLE001
            return self._error(e)
        return 0

    def _set_string_raw(self, cc, vr_array, nn, ptr) -> int:
        ks = list(vr_array)
        vals = [ptr[i].decode("utf-8") for i in range(len(ks))]
        try:
            self.write_inputs(ks, vals)
        except Exception as e:  # noqa: BLE001
            return self._error(e)
        return 0

    def write_inputs(self, ks: Sequence[int], values: Sequence) -> None:
        self.write(ks, values)

    def _error(self, e: BaseException) -> int:
        self.last_error = str(e)
        return _status_of(e)

    def _setup(self, cc, tol_defined, tol, t0, stop_defined, stop) -> int:
        self.t0 = float(t0.value)
        self.stop = float(stop.value) if stop_defined.value else math.inf
        return 0

    def _enter_init(self, cc) -> int:
        try:
            if self.v3:
                self.fmu.enterInitializationMode(tolerance=self.tolerance, startTime=self.t0,
                                                 stopTime=None if math.isinf(self.stop) else self.stop)
            else:
                self.fmu.setupExperiment(tolerance=self.tolerance, startTime=self.t0,
                                         stopTime=None if math.isinf(self.stop) else self.stop)
                self.fmu.enterInitializationMode()
        except Exception as e:  # noqa: BLE001
            return self._error(e)
        return 0

    def _exit_init(self, cc) -> int:
        try:
            self.fmu.exitInitializationMode()
        except Exception as e:  # noqa: BLE001
            return self._error(e)
        return 0

    def _do_step(self, cc, t, h, flag) -> int:  # pragma: no cover - overridden
        raise NotImplementedError

    # ---------------------------------------------------------------- state
    def get_state(self):
        return self.fmu.getFMUState() if self.v3 else self.fmu.getFMUstate()

    def set_state(self, state) -> None:
        if self.v3:
            self.fmu.setFMUState(state)
        else:
            self.fmu.setFMUstate(state)

    def free_state(self, state) -> None:
        if self.v3:
            self.fmu.freeFMUState(state)
        else:
            self.fmu.freeFMUstate(state)

    def terminate(self) -> None:
        self.fmu.terminate()

    def free(self) -> None:
        self.fmu.freeInstance()


def _convert(typ: str, x):
    if typ in _FLOATS:
        return float(x)
    if typ == "Boolean":
        return bool(x)
    if typ == "String":
        return str(x)
    return int(round(x)) if isinstance(x, float) else int(x)


class Fmi3CoSimulation(Adapter):
    """An FMI 3.0 co-simulation FMU: ``fmi3DoStep`` with ``terminateSimulation`` honoured."""

    def __init__(self, info, fmu):
        super().__init__(info, fmu)
        f = fmu.dll.fmi3DoStep
        self._dostep = f
        self._ev = ctypes.c_bool()
        self._term = ctypes.c_bool()
        self._early = ctypes.c_bool()
        self._last = c_double()
        f.argtypes = [ctypes.c_void_p, c_double, c_double, ctypes.c_bool, POINTER(ctypes.c_bool),
                      POINTER(ctypes.c_bool), POINTER(ctypes.c_bool), POINTER(c_double)]
        f.restype = ctypes.c_int

    def _exit_init(self, cc) -> int:
        st = super()._exit_init(cc)
        return st

    def _do_step(self, cc, t, h, flag) -> int:
        tt, hh = float(t.value), float(h.value)
        st = self._dostep(self.fmu.component, tt, hh, True, byref(self._ev), byref(self._term),
                          byref(self._early), byref(self._last))
        if self._term.value and st <= 2:
            self.terminated_at = self._last.value if (self._early.value or st == 2) else tt + hh
            return 2
        return st


class _NoInput:
    def apply(self, *args, **kwargs):
        return None


class ModelExchange(Adapter):
    """A model-exchange FMU (FMI 2.0 or 3.0) integrated by the master.

    Parameters
    ----------
    info : ComponentInfo
        ``info.solver`` holds ``method`` (one of :data:`SOLVERS`), ``rtol``, ``atol``
        (absolute tolerance, scaled by the states' nominal values), ``max_step`` (s),
        ``max_event_iterations`` and ``max_events_per_step`` (the bounds, module docstring).
    fmu : fmpy FMU2Model or FMU3Model (instantiated)
    """

    def __init__(self, info, fmu):
        super().__init__(info, fmu)
        s = dict(info.solver)
        self.method = s.get("method", "cvode")
        self.rtol = float(s.get("rtol", 1e-6))
        self.atol = s.get("atol")
        self.max_step = float(s.get("max_step", math.inf))
        self.max_event_iterations = int(s.get("max_event_iterations", MAX_EVENT_ITERATIONS))
        self.max_events_per_step = int(s.get("max_events_per_step", MAX_EVENTS_PER_STEP))
        self.tolerance = self.rtol
        self.nx = info.n_states
        self.nz = info.n_event_indicators
        self.state_names = tuple(info.state_names) or tuple(f"x[{i + 1}]" for i in range(self.nx))
        self.derivatives_call = "fmi3GetContinuousStateDerivatives" if self.v3 else "fmi2GetDerivatives"
        self.needs_completed = info.needs_completed_integrator_step
        self.time = 0.0
        self.next_event: float | None = None
        self.solver = None
        self._discrete_pending: list[tuple[int, Any]] = []
        self._continuous_inputs = {v.vr for v in info.variables.values()
                                   if v.causality == "input" and v.variability == "continuous"}
        self._inputs_changed = False
        self.stats = {"events": 0, "state_events": 0, "time_events": 0, "step_events": 0, "resets": 0}
        self.event_times: list[tuple[float, str]] = []
        self._initialized = False
        #: (time, indices, values) of the last non-finite derivatives seen in the current interval
        self.nonfinite: tuple[float, list[int], list[float]] | None = None

    # -------------------------------------------------------------- failures
    def solver_name(self) -> str:
        return "CVode" if self.method == "cvode" else f"scipy solve_ivp ({self.method.split('-', 1)[1]})"

    def as_failure(self, e: BaseException, t: float) -> SolverFailure:
        """``e`` (an fmpy ``FMICallException`` names its FMI function) as a :class:`SolverFailure` at ``t``."""
        if isinstance(e, SolverFailure):
            return e
        fn = getattr(e, "function", None)
        if fn:
            st = _status_of(e)
            return SolverFailure(f"{fn} returned {_STATUS[st] if st < len(_STATUS) else st}", time=t, status=st)
        return SolverFailure(f"model exchange failed ({type(e).__name__}: {e})", time=t)

    def check_derivatives(self, t: float, dx: Sequence[float]) -> bool:
        """Whether the derivatives ``dx`` at ``t`` are finite; the last non-finite ones are noted."""
        total = sum(dx)
        if total == total and abs(total) != math.inf:
            return True
        bad = [i for i, x in enumerate(dx) if not math.isfinite(x)]
        if not bad:                    # finite values whose sum overflowed
            return True
        if self.nonfinite is None:     # the first in the interval (later ones may follow from it)
            self.nonfinite = (t, bad, [dx[i] for i in bad])
        return False

    def nonfinite_failure(self, why: str) -> SolverFailure:
        """The failure "NaN in the derivatives of v" from :attr:`nonfinite` (the solver then gave up: ``why``)."""
        t, bad, vals = self.nonfinite
        kinds = sorted({"NaN" if x != x else "inf" for x in vals}, reverse=True)
        names = ", ".join(self.state_names[i] if i < len(self.state_names) else f"x[{i + 1}]" for i in bad)
        got = ", ".join(f"{self.state_names[i] if i < len(self.state_names) else i}' = {x!r}"
                        for i, x in zip(bad, vals))
        return SolverFailure(f"{' and '.join(kinds)} in the derivatives of {names}", time=t, variable=names,
                             hint=f"{self.derivatives_call} returned {got}; {why}.")

    def _fail_with(self, e: BaseException, t_from: float, t_to: float | None) -> int:
        """Keep ``e`` as :attr:`failure` (with where the integration was) and return its status.

        ``t_to`` None: in the initialisation (its event iteration)."""
        f = self.as_failure(e, self.time)
        reached = f", reached t = {self.time:.9g} s" if self.time > t_from else ""
        where = (f"(In the initial event iteration of {self.info.name}, {self.info.fmu_path.name}.)" if t_to is None
                 else f"(The master was integrating {self.info.name}, {self.info.fmu_path.name}, with "
                      f"{self.solver_name()} from t = {t_from:.9g} s to {t_to:.9g} s{reached}.)")
        f.hint = f"{f.hint} {where}".strip()
        self.failure = f
        self.last_error = None
        return f.status

    # -------------------------------------------------------------- lifecycle
    def _exit_init(self, cc) -> int:
        try:
            self.fmu.exitInitializationMode()
            self.time = self.t0
            self._event_iteration(initial=True)
            self._make_solver()
            self._initialized = True
        except _Terminated:
            self.terminated_at = self.time
        except Exception as e:  # noqa: BLE001
            return self._fail_with(e, self.t0, None)
        return 0

    def _event_iteration(self, *, initial: bool = False) -> None:
        """Discrete-state update loop (FMI 2.0 newDiscreteStates, FMI 3.0 updateDiscreteStates), bounded."""
        fmu = self.fmu
        if not initial:
            fmu.enterEventMode()
        if self._discrete_pending:
            ks, vals = zip(*self._discrete_pending)
            self._discrete_pending = []
            self.write(list(ks), list(vals))
        again, terminate = True, False
        n = 0
        while again and not terminate:
            if n == self.max_event_iterations:
                call, flag = (("fmi3UpdateDiscreteStates", "discreteStatesNeedUpdate") if self.v3 else
                              ("fmi2NewDiscreteStates", "newDiscreteStatesNeeded"))
                raise SolverFailure(
                    f"the event iteration did not converge: {call} still returned {flag} = true after {n} "
                    "iterations", time=self.time,
                    hint=f"Raise [components.{self.info.name}.solver].max_event_iterations (now {n}) if the FMU "
                         "needs more; otherwise the FMU's discrete equations have no fixed point at this time.")
            self.check_stop()
            n += 1
            if self.v3:
                again, terminate, _, _, defined, t_next = fmu.updateDiscreteStates()
            else:
                again, terminate, _, _, defined, t_next = fmu.newDiscreteStates()
            self.next_event = t_next if defined else None
        if terminate:
            raise _Terminated()
        fmu.enterContinuousTimeMode()

    def _make_solver(self) -> None:
        fmu = self.fmu
        get_dx = fmu.getContinuousStateDerivatives if self.v3 else fmu.getDerivatives
        if self.method == "cvode":
            self.solver = _cvode_solver(self, nx=self.nx, nz=self.nz, get_x=fmu.getContinuousStates,
                                        set_x=fmu.setContinuousStates, get_dx=get_dx, get_z=fmu.getEventIndicators,
                                        get_nominals=fmu.getNominalsOfContinuousStates, set_time=fmu.setTime,
                                        input=_NoInput(), startTime=self.time, maxStep=self.max_step,
                                        relativeTolerance=self.rtol, maxNumSteps=CVODE_MAX_STEPS)
            if self.atol is not None and self.nx:
                from fmpy.sundials import CVodeSVtolerances
                self.solver.npabstol[:] = self.solver.npabstol / self.rtol * float(self.atol)
                CVodeSVtolerances(self.solver.cvode_mem, self.rtol, self.solver.abstol)
        else:
            self.solver = _ScipySolver(self, self.method.split("-", 1)[1])

    # -------------------------------------------------------------- inputs
    def write_inputs(self, ks: Sequence[int], values: Sequence) -> None:
        if not self._initialized:
            self.write(ks, values)
            return
        # continuous inputs may be set in continuous-time mode; everything else (discrete
        # inputs, tunable parameters) only in event mode
        cont, disc = [], []
        for k, x in zip(ks, values):
            (cont if k in self._continuous_inputs else disc).append((k, x))
        if cont:
            # a continuous input may change at a communication point: the solver restarts there
            old = self.read([k for k, _ in cont])
            new = [float(x) for _, x in cont]
            if old != new:
                self.write([k for k, _ in cont], new)
                self._inputs_changed = True
        if disc:
            old = self.read([k for k, _ in disc])
            changed = [(k, x) for (k, x), o in zip(disc, old) if _convert(self.info.elements[k][0], x) != o]
            self._discrete_pending.extend(changed)

    # -------------------------------------------------------------- step
    def _do_step(self, cc, t, h, flag) -> int:
        if self.terminated_at is not None:
            return 2
        t_from = float(t.value)
        t_end = t_from + float(h.value)
        try:
            if self._discrete_pending:
                self._event_iteration()
                self._note_event("input")
                self._reset()
            elif self._inputs_changed:
                self._reset()
            self._inputs_changed = False
            self._integrate_to(t_end)
        except _Terminated:
            self.terminated_at = self.time
            return 2
        except Exception as e:  # noqa: BLE001
            return self._fail_with(e, t_from, t_end)
        return 0

    def get_state(self):
        """The FMU state plus what the master holds (time, next time event, pending inputs).

        The solver restarts here (as it does after :meth:`set_state`), so a run resumed from
        the state repeats the run after this call bit for bit.
        """
        if self.solver is not None:
            self._reset()
        return (super().get_state(), self.time, self.next_event, list(self._discrete_pending), self.terminated_at)

    def set_state(self, state) -> None:
        """Restore a :meth:`get_state` result; the solver restarts from the restored states."""
        fmu_state, self.time, self.next_event, pending, self.terminated_at = state
        super().set_state(fmu_state)
        self._discrete_pending = list(pending)
        if self.solver is not None:
            self._reset()

    def free_state(self, state) -> None:
        super().free_state(state[0])

    def _reset(self) -> None:
        self.solver.reset(self.time)
        self.stats["resets"] += 1

    def _note_event(self, kind: str) -> None:
        self.stats["events"] += 1
        self.event_times.append((self.time, kind))
        if len(self.event_times) > 10000:
            del self.event_times[:5000]

    def _zeno(self, t_from: float, t_end: float, n: int) -> SolverFailure:
        """The failure for more than ``max_events_per_step`` events in one communication step."""
        last = [t for t, _ in self.event_times[-10:]]
        span = last[-1] - last[0] if len(last) > 1 else 0.0
        return SolverFailure(
            f"{n} events in one communication step (t = {t_from:.9g} to {t_end:.9g} s), the last {len(last)} of "
            f"them within {span:.3g} s: events accumulate (Zeno behaviour, such as a bouncing ball coming to rest), "
            "and the integration cannot pass that point", time=self.time,
            hint=f"The run stops here rather than go on with a wrong state. Model the accumulation point in the FMU "
                 f"(e.g. a resting state), or raise [components.{self.info.name}.solver].max_events_per_step "
                 f"(now {self.max_events_per_step}) if the events are real.")

    def _integrate_to(self, t_end: float) -> None:
        fmu = self.fmu
        stuck = 0
        events = 0
        t_from = self.time
        while self.time < t_end and not _close(self.time, t_end):
            self.check_stop()
            t_before = self.time
            t_next = t_end
            time_event = False
            if self.next_event is not None and self.next_event <= t_end + 1e-12 * max(1.0, abs(t_end)):
                if self.next_event <= self.time or _close(self.next_event, self.time):
                    t_next = self.time
                else:
                    t_next = min(self.next_event, t_end)
                time_event = True
            if t_next > self.time:
                state_event, _, t_reached = self.solver.step(self.time, t_next)
            else:
                state_event, t_reached = False, self.time
            if time_event and not state_event:
                t_reached = self.next_event if _close(t_reached, self.next_event) else t_reached
            self.time = t_reached
            fmu.setTime(self.time)
            step_event = False
            if self.needs_completed:
                step_event, terminate = fmu.completedIntegratorStep()
                if terminate:
                    raise _Terminated()
            time_event = time_event and not state_event and (self.next_event is not None
                                                             and _close(self.time, self.next_event))
            if state_event or time_event or step_event:
                kind = "state" if state_event else ("time" if time_event else "step")
                self.stats[f"{kind}_events"] += 1
                self._event_iteration()
                self._note_event(kind)
                self._reset()
                events += 1
                if events > self.max_events_per_step:
                    raise self._zeno(t_from, t_end, events)
            stuck = stuck + 1 if self.time <= t_before else 0
            if stuck > MAX_EVENTS_WITHOUT_PROGRESS:
                raise SolverFailure(f"more than {MAX_EVENTS_WITHOUT_PROGRESS} events at t = {self.time:.9g} s "
                                    "without time advancing (chattering or a Zeno point)", time=self.time)


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))


_CVODE_CLASS = None


def _cvode_solver(me: ModelExchange, **kwargs):
    """fmpy's :class:`~fmpy.sundials.CVodeSolver` with guarded callbacks (built once, on first use).

    The right-hand side and root callbacks run inside CVode (C): an exception there would
    only be printed by ctypes and CVode would go on with garbage.  Here each callback reads
    the stop flag, checks the derivatives, and catches everything: it returns -1 (CVode
    stops: unrecoverable) for an exception or a stop, 1 (recoverable: CVode retries with a
    smaller step) for non-finite derivatives, -1 after :data:`NONFINITE_RETRIES` of those, and :meth:`step`
    raises the kept exception outside CVode.  SUNDIALS' own printing to stderr is replaced by
    the message in the error.
    """
    global _CVODE_CLASS
    if _CVODE_CLASS is None:
        from ctypes import c_int, c_void_p

        from fmpy.sundials import CVodeSolver, NV_DATA_S
        from fmpy.sundials.libraries import sundials_core, sundials_cvode
        from fmpy.sundials.sundials_context import SUNContext_PushErrHandler

        clear = sundials_core.SUNContext_ClearErrHandlers
        clear.argtypes, clear.restype = [c_void_p], c_int
        hnil = sundials_cvode.CVodeSetMaxHnilWarns
        hnil.argtypes, hnil.restype = [c_void_p, c_int], c_int

        class _GuardedCVode(CVodeSolver):
            def __init__(self, me, **kw):
                self.me = me
                self.exc: BaseException | None = None
                super().__init__(**kw)
                clear(self.sunctx)                    # no printing to stderr: the error says it
                SUNContext_PushErrHandler(self.sunctx, self.ehfun_, None)
                hnil(self.cvode_mem, -1)              # no "t + h = t" warnings on stderr

            def f(self, t, y, ydot, user_data):
                try:
                    self.me.check_stop()
                    super().f(t, y, ydot, user_data)
                    if not self.discrete and not self.me.check_derivatives(t, NV_DATA_S(ydot)[:self.nx]):
                        self.retries += 1
                        return 1 if self.retries <= NONFINITE_RETRIES else -1
                except BaseException as e:  # noqa: BLE001 - nothing may escape into C
                    if self.exc is None:
                        self.exc = e if isinstance(e, KeyboardInterrupt) else self.me.as_failure(e, t)
                    return -1
                return 0

            def g(self, t, y, gout, user_data):
                try:
                    self.me.check_stop()
                    return super().g(t, y, gout, user_data)
                except BaseException as e:  # noqa: BLE001
                    if self.exc is None:
                        self.exc = e if isinstance(e, KeyboardInterrupt) else self.me.as_failure(e, t)
                    return -1

            def step(self, t, tNext):
                self.exc = None
                self.retries = 0
                self.me.nonfinite = None
                try:
                    return super().step(t, tNext)
                except RuntimeError as e:
                    if self.exc is not None:
                        raise self.exc from None
                    why = (self.error_info[3] if self.error_info else str(e)).strip().rstrip(".")
                    if self.me.nonfinite is not None:
                        raise self.me.nonfinite_failure(f"CVode gave up: {why}") from None
                    raise SolverFailure(f"CVode failed: {why}", time=self.me.time,
                                        hint=f"CVode stops after {CVODE_MAX_STEPS} internal steps in one interval "
                                             "(mxstep): a max_step too small, a stiff model, or a discontinuity "
                                             "without an event indicator?") from None

        _CVODE_CLASS = _GuardedCVode
    return _CVODE_CLASS(me, **kwargs)


class _ScipySolver:
    """``scipy.integrate.solve_ivp`` over one interval, stopping at the first event-indicator sign change."""

    def __init__(self, me: ModelExchange, method: str):
        self.me = me
        self.method = method
        self.nx, self.nz = me.nx, me.nz
        self.x = np.zeros(self.nx)
        self.dx = np.zeros(self.nx)
        self.z = np.zeros(self.nz)
        self.nominal = np.ones(self.nx)
        self.evaluations = 0
        if self.nx:
            me.fmu.getNominalsOfContinuousStates(self.nominal.ctypes.data_as(POINTER(c_double)), self.nx)

    def _set(self, t: float, y: np.ndarray) -> None:
        fmu = self.me.fmu
        fmu.setTime(t)
        if self.nx:
            yy = np.ascontiguousarray(y, dtype=float)
            fmu.setContinuousStates(yy.ctypes.data_as(POINTER(c_double)), self.nx)

    def _rhs(self, t, y):
        me = self.me
        me.check_stop()
        self.evaluations += 1
        if self.evaluations > SCIPY_MAX_EVALUATIONS:
            raise SolverFailure(
                f"scipy solve_ivp ({self.method}) made {SCIPY_MAX_EVALUATIONS} evaluations of the derivatives "
                f"in one interval and reached only t = {t:.9g} s: no progress", time=t,
                hint="A max_step too small, or a stiff model (try method \"cvode\" or \"scipy-Radau\")?")
        try:
            self._set(t, y)
            if self.nx:
                get = me.fmu.getContinuousStateDerivatives if me.v3 else me.fmu.getDerivatives
                get(self.dx.ctypes.data_as(POINTER(c_double)), self.nx)
        except Exception as e:  # noqa: BLE001
            raise me.as_failure(e, t) from None
        if self.nx:
            me.check_derivatives(t, self.dx.tolist())
        return self.dx.copy()

    def _indicator(self, i: int, direction: float = 0.0):
        def g(t, y):
            self.me.check_stop()
            try:
                self._set(t, y)
                self.me.fmu.getEventIndicators(self.z.ctypes.data_as(POINTER(c_double)), self.nz)
            except Exception as e:  # noqa: BLE001
                raise self.me.as_failure(e, t) from None
            return float(self.z[i])
        g.terminal = True
        g.direction = direction
        return g

    def _departure(self, t: float, y0: np.ndarray, t_next: float) -> np.ndarray:
        """Signs the event indicators take just after ``t`` (an explicit Euler probe a tiny step ahead)."""
        fmu = self.me.fmu
        dt = 1e-9 * max(t_next - t, 1e-300)
        yp = y0 + dt * self._rhs(t, y0) if self.nx else y0
        self._set(t + dt, yp)
        zp = np.zeros(self.nz)
        fmu.getEventIndicators(zp.ctypes.data_as(POINTER(c_double)), self.nz)
        return np.sign(zp)

    def step(self, t: float, t_next: float):
        from scipy.integrate import solve_ivp
        fmu = self.me.fmu
        self.me.nonfinite = None
        self.evaluations = 0
        if self.nx:
            fmu.getContinuousStates(self.x.ctypes.data_as(POINTER(c_double)), self.nx)
        y0 = self.x.copy()
        atol = (self.me.atol if self.me.atol is not None else self.me.rtol) * self.nominal
        # an indicator that is (numerically) zero at the start of the interval has just been
        # handled by an event; scipy would report it again at once (a sign change from 0), so it
        # takes part with a direction only: the crossing back from the side it leaves zero to
        # (found by a probe a tiny step ahead); one that stays zero there is left out. (Left
        # out altogether, a bouncing ball's next impact in the same communication step was
        # missed and the ball fell through the floor.)
        z0 = np.zeros(self.nz)
        signs = np.zeros(self.nz)
        if self.nz:
            self._set(t, y0)
            fmu.getEventIndicators(z0.ctypes.data_as(POINTER(c_double)), self.nz)
            signs = np.where(np.abs(z0) > 1e-12, np.sign(z0), 0.0)
            if not signs.all():
                away = self._departure(t, y0, t_next)
                signs = np.where(signs != 0, signs, away)
        events = [self._indicator(i) if abs(z0[i]) > 1e-12 else self._indicator(i, -signs[i])
                  for i in range(self.nz) if signs[i] != 0]
        if self.nx == 0:
            y0 = np.zeros(1)
            rhs = lambda t, y: np.zeros(1)  # noqa: E731
            atol = np.ones(1)
        else:
            rhs = self._rhs
        sol = solve_ivp(rhs, (t, t_next), y0, method=self.method, rtol=self.me.rtol, atol=atol,
                        max_step=self.me.max_step, events=events or None, dense_output=bool(events))
        if sol.status < 0:
            why = f"scipy solve_ivp ({self.method}) failed at t = {sol.t[-1]:.9g} s: {sol.message.rstrip('.')}"
            if self.me.nonfinite is not None:
                raise self.me.nonfinite_failure(why)
            raise SolverFailure(why, time=float(sol.t[-1]))
        t_end = float(sol.t[-1])
        y_end = sol.y[:, -1]
        state_event = sol.status == 1
        if state_event:
            # scipy's root may lie on either side of the crossing; the FMU's event update needs
            # the indicator's new sign (as CVode returns it), so step just past the root
            te = min(float(x[0]) for x in sol.t_events if len(x))
            dt = 1e-15 * max(1.0, abs(te))
            while True:  # (the dense output extrapolates the last step over these few ulps)
                tc = min(te + dt, t_next)
                yc = sol.sol(tc)
                self._set(tc, yc)
                fmu.getEventIndicators(self.z.ctypes.data_as(POINTER(c_double)), self.nz)
                if np.any((np.sign(self.z) != signs) & (signs != 0)) or tc >= t_next or dt > 1e-6:
                    break
                dt *= 2.0
            t_end, y_end = tc, yc
        if self.nx:
            self._set(t_end, y_end)
        else:
            fmu.setTime(t_end)
        return state_event, None, t_end

    def reset(self, time: float) -> None:
        return None


def make_adapter(info, fmu):
    """The adapter for ``info``'s kind (``info.interface`` "cs" or "me", ``info.fmi_version``)."""
    if info.interface == "me":
        return ModelExchange(info, fmu)
    return Fmi3CoSimulation(info, fmu)
