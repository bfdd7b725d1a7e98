"""The scenario model: frozen, validated, FMI-free dataclasses (what :func:`load_scenario` returns).

Time grid
---------
Communication points are ``t_k = start + k*step`` for ``k = 0 .. n_steps`` where
``n_steps = (stop - start)/step`` must be an integer within a relative tolerance
of :data:`GRID_RTOL`.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Union

__all__ = ["ALGORITHMS", "GRID_RTOL", "Component", "Connection", "Event", "Experiment", "Output", "Scenario",
           "Setting", "Value"]

#: A parameter / event value as written in TOML (vectors are expanded on load).
Value = Union[bool, int, float, str]

#: The algorithm names a scenario may give: the one list (``armcosim.master.algorithms``
#: implements exactly these and checks on import that its registry matches).
ALGORITHMS = ("jacobi", "gauss-seidel", "jacobi-sampled", "adaptive")

#: Relative tolerance used to decide that a ratio of times is an integer.
GRID_RTOL = 1e-9


@dataclass(frozen=True)
class Setting:
    """One value given to one scalar variable of one component.

    Attributes
    ----------
    component : str
        Instance name.
    variable : str
        Variable name in the FMU (vector shorthand already expanded: ``kp[1]``).
    value : bool, int, float or str
        The value as written in the scenario (or the override).
    origin : str
        Where it was written, for messages: ``"[components.plant].parameters.m_b"``.
    vector : int
        For an element of a list (``kp = [1, 2]`` gives ``kp[1]``, ``kp[2]``): the list's
        length, which :func:`armcosim.master.resolve` checks against the vector's; 0 otherwise.
        A scalar given to a vector's base name (``kp = 5``) is expanded to every element there.
    """

    component: str
    variable: str
    value: Value
    origin: str
    vector: int = 0


@dataclass(frozen=True)
class Component:
    """A component: one instance of one FMU.

    Attributes
    ----------
    name : str
        Instance name (``[components.NAME]``).
    fmu : str
        The FMU file as written in the scenario.
    fmu_path : pathlib.Path or None
        The file found on the FMU search path, ``None`` if not found (then the
        scenario has a problem and was not returned by :func:`load_scenario`).
    parameters : tuple of Setting
        Start values set during initialisation, in file order (overrides last).
    step_multiple : int
        The component steps every ``step_multiple`` base steps.
    interface : str or None
        "co-simulation", "model-exchange" or None (co-simulation when the FMU offers it).
    solver : Mapping
        Model exchange: ``method`` (cvode, scipy-RK45, ...), ``rtol``, ``atol``, ``max_step``.
    inputs : InputTable or None
        A signal table driving inputs of this component (``[components.NAME].inputs``), read when
        the scenario is resolved against the FMUs (:mod:`armcosim.scenario.signal_table`).
    """

    name: str
    fmu: str
    fmu_path: Path | None
    parameters: tuple[Setting, ...] = ()
    step_multiple: int = 1
    interface: str | None = None
    solver: Mapping[str, Any] = field(default_factory=dict)
    inputs: Any = None


@dataclass(frozen=True)
class Connection:
    """A connection ``from = "a.y"`` → ``to = "b.u"`` as written (maybe vector shorthand).

    Attributes
    ----------
    source, target : str
        ``"instance.variable"`` strings.
    origin : str
        ``"[[connections]] #3"`` (1-based), for messages.
    """

    source: str
    target: str
    origin: str

    @property
    def source_component(self) -> str:
        return self.source.split(".", 1)[0]

    @property
    def source_variable(self) -> str:
        return self.source.split(".", 1)[1]

    @property
    def target_component(self) -> str:
        return self.target.split(".", 1)[0]

    @property
    def target_variable(self) -> str:
        return self.target.split(".", 1)[1]


@dataclass(frozen=True)
class Experiment:
    """Time grid and algorithm.

    Attributes
    ----------
    start, stop, step : float
        Seconds.  ``t_k = start + k*step``.
    n_steps : int
        ``(stop - start)/step``, checked to be an integer.
    algorithm : str
        ``"jacobi"``, ``"gauss-seidel"``, ``"jacobi-sampled"`` or ``"adaptive"``.
    order : tuple of str or None
        Component order for Gauss-Seidel (and tie-breaking for Jacobi).
    loop_tolerance : float
        An algebraic loop is solved when every loop output ``x`` has ``|G(x) - x| <= tol * max(1, |x|)``.
    loop_max_iterations : int
        Iterations of the loop solver at one communication point before it gives up (an error).
    """

    start: float
    stop: float
    step: float
    n_steps: int
    algorithm: str = "jacobi"
    order: tuple[str, ...] | None = None
    loop_tolerance: float = 1e-12
    loop_max_iterations: int = 100
    #: ``algorithm = "adaptive"`` only: the macro step's bounds (s, multiples of ``step``; None: ``step``
    #: and no bound but the next output row or event) and the local error tolerances.
    step_min: float | None = None
    step_max: float | None = None
    rtol: float = 1e-6
    atol: float = 1e-6
    #: ``algorithm = "adaptive"`` only: ``"richardson"`` (three tracks at H, H/2, H/4, extrapolated
    #: globally, with an estimate of the reported values' error: master/richardson.py) or ``"none"``
    #: (step doubling, the halves kept: master/adaptive.py).
    extrapolation: str = "richardson"

    def time(self, k: int) -> float:
        """Communication point ``t_k = start + k*step`` (s)."""
        return self.start + k * self.step


@dataclass(frozen=True)
class Event:
    """A timed event: at ``time`` (a communication point) set the given variables.

    Attributes
    ----------
    time : float
        Seconds, as written.
    index : int
        The communication point: ``time == start + index*step``.
    settings : tuple of Setting
        What to set (vector shorthand expanded).
    origin : str
        ``"[[events]] #1"``.
    """

    time: float
    index: int
    settings: tuple[Setting, ...]
    origin: str


@dataclass(frozen=True)
class Output:
    """What to record.

    Attributes
    ----------
    variables : tuple of str or None
        ``"instance.variable"`` (vector shorthand allowed); ``None`` = every output.
    interval : int
        Record every ``interval`` base steps (from ``output_interval``); the stop
        time is always recorded too.
    """

    variables: tuple[str, ...] | None = None
    interval: int = 1


@dataclass(frozen=True, repr=False)
class Scenario:
    """A loaded and validated scenario: pure data, no FMI.

    Attributes
    ----------
    path : pathlib.Path
        The scenario file.
    sha256 : str
        Hash of the file's bytes.
    description : str
        Top-level ``description``.
    components : tuple of Component
        In file order.
    connections : tuple of Connection
    experiment : Experiment
    events : tuple of Event
        Sorted by time (stable: file order for equal times).
    output : Output
    metadata : Mapping
        Free-form ``[metadata]`` table (read-only).
    overrides : Mapping
        The overrides applied on top of the file (for the run record).
    document : Mapping or None
        The scenario's tables as read, before overrides (read-only; what
        ``with_connections`` and the run record start from).
    text : str or None
        The TOML text it was read from (``None`` for an SSP or a changed document).
    lines : Mapping or None
        Line of each key in ``text`` (:func:`armcosim.scenario.lines.key_lines`), for messages.
    archive : Mapping or None
        The SSP the scenario was read from, ``{"path", "sha256", "members": {component:
        member}}``, recorded in ``run.json`` so that a rerun re-extracts the very FMUs
        (:func:`armcosim.provenance.rerun_scenario`).

    A scenario is changed with the functions ``with_parameters``, ``with_experiment`` and
    ``with_connections`` of :mod:`armcosim.scenario.edit` (file-level checks) or of
    :mod:`armcosim.api` (and the checks against the FMUs): each returns a new one.
    """

    path: Path
    sha256: str
    description: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    experiment: Experiment
    events: tuple[Event, ...] = ()
    output: Output = field(default_factory=Output)
    metadata: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    overrides: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    document: Mapping[str, Any] | None = field(default=None, repr=False, compare=False)
    text: str | None = field(default=None, repr=False, compare=False)
    lines: Mapping[str, int] | None = field(default=None, repr=False, compare=False)
    archive: Mapping[str, Any] | None = field(default=None, repr=False, compare=False)

    def __repr__(self) -> str:
        """One line a notebook can show: file, components and their FMUs, the time grid, the counts
        of connections, parameters, events and overrides (the whole dataclass is ~6 kB; its fields
        stay readable one by one)."""
        comps = ", ".join(f"{c.name}={Path(c.fmu).name}" for c in self.components)
        e = self.experiment
        n_par = sum(len(c.parameters) for c in self.components)
        over = f", overrides={sorted(self.overrides)}" if self.overrides else ""
        return (f"<Scenario {self.path.name}: {comps}; t = {e.start:g}..{e.stop:g} s step {e.step:g} s "
                f"({e.n_steps} steps, {e.algorithm}); {len(self.connections)} connections, {n_par} parameters, "
                f"{len(self.events)} events{over}>")

    def component(self, name: str) -> Component:
        """The component called ``name`` (KeyError if there is none)."""
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)

    @property
    def component_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.components)
