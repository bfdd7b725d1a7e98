"""Resolve a :class:`~armcosim.scenario.Scenario` against the FMUs' modelDescriptions.

:func:`resolve` reads each FMU's ``modelDescription.xml`` with
:func:`fmpy.read_model_description` (no FMU is instantiated), binds every name to
its value reference, expands vector shorthand (``plant.phi`` → ``phi[1]``,
``phi[2]``, ...), and checks causality, types, units, min/max, inputs fed twice,
event targets and, for Jacobi, algebraic loops through direct feedthrough read
from ``<ModelStructure><Outputs>``.  All problems are raised together as one
:class:`~armcosim.errors.ScenarioError`.  Nothing after :func:`resolve` sees TOML.
"""
from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from ..archive import ArchiveError, check_fmu
from ..errors import ArmCosimError, ScenarioError
from ..safeio import FileRefused, sha256_file
from ..scenario import Scenario, Setting, Value
from ..scenario.toml import suggest
from .algorithms import Algorithm, Plan, get_algorithm

__all__ = ["ComponentInfo", "Link", "ResolvedEvent", "System", "UnfedInput", "VariableInfo", "expand", "resolve",
           "read_component_info"]

#: Types the master exchanges through its float64 store (FMI 3.0 types are mapped onto these:
#: Float64/Float32 -> Real, Int8..UInt64 -> Integer; see ``VariableInfo.fmi_type``).
NUMERIC_TYPES = ("Real", "Integer", "Enumeration", "Boolean")
#: Every type that can be connected, set and recorded (String outside the float store).
EXCHANGED_TYPES = NUMERIC_TYPES + ("String",)

#: FMI 3.0 variable types -> the master's type names (None: not supported by the master).
FMI3_TYPES = {"Float64": "Real", "Float32": "Real", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
              "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer",
              "UInt64": "Integer", "Boolean": "Boolean", "String": "String", "Enumeration": "Enumeration",
              "Binary": None, "Clock": None}
#: Value ranges of the integer types (FMI 2.0 Integer is a C int).
INT_RANGE = {"Integer": (-2**31, 2**31 - 1), "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1),
             "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1),
             "UInt32": (0, 2**32 - 1), "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1)}

_TYPE_WORD = {"Real": "a float", "Integer": "an integer", "Enumeration": "an integer (enumeration)",
              "Boolean": "a boolean (true/false)", "String": "a string"}


@dataclass(frozen=True)
class VariableInfo:
    """One scalar variable of a modelDescription (the fields the master uses)."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    initial: str | None
    unit: str | None
    start: str | None
    min: float | None
    max: float | None
    description: str | None
    #: The FMU's own type name (FMI 3.0: "Float32", "Int8", ...; FMI 2.0: same as ``type``).
    fmi_type: str | None = None
    #: An Enumeration's items ``((value, name), ...)`` from its declared type (empty otherwise).
    items: tuple = ()


@dataclass(frozen=True)
class ComponentInfo:
    """A component bound to its FMU's modelDescription.

    Attributes
    ----------
    name : str
        Instance name.
    fmu_path : pathlib.Path
    sha256, guid, model_identifier, model_name : str
    generation_tool : str or None
    variables : Mapping[str, VariableInfo]
        Every scalar variable by name.
    outputs : tuple of str
        Outputs of numeric type, in modelDescription order (what is exchanged and recorded).
    dependencies : Mapping[str, tuple of str]
        For each output, the inputs it depends on directly (feedthrough).
    declared : Mapping[str, bool]
        Whether the output's ``dependencies`` attribute was present (if not, FMI
        says it may depend on every input).
    start_values : tuple of (VariableInfo, value, origin)
        Values to set during initialisation (from ``parameters`` and overrides).
    step_multiple : int
    """

    name: str
    fmu_path: Path
    sha256: str
    guid: str
    model_identifier: str
    model_name: str
    generation_tool: str | None
    variables: Mapping[str, VariableInfo]
    outputs: tuple[str, ...]
    dependencies: Mapping[str, tuple[str, ...]]
    declared: Mapping[str, bool]
    start_values: tuple[tuple[VariableInfo, Value, str], ...] = ()
    step_multiple: int = 1
    #: "2.0" or "3.0"
    fmi_version: str = "2.0"
    #: "cs" (co-simulation) or "me" (model exchange, integrated by the master)
    interface: str = "cs"
    #: For FMI 3.0 and model-exchange components: ``VariableInfo.vr`` -> (FMI type, value
    #: reference, offset in the array, array size) (see :mod:`armcosim.master.fmi.kinds`).
    elements: Mapping[int, tuple[str, int, int, int]] = field(default_factory=dict)
    n_states: int = 0
    #: Model exchange: the continuous states' names, in the order of the state vector.
    state_names: tuple[str, ...] = ()
    n_event_indicators: int = 0
    needs_completed_integrator_step: bool = True
    can_get_set_state: bool = False
    #: Model exchange: solver settings (method, rtol, atol, max_step) from the scenario.
    solver: Mapping[str, Any] = field(default_factory=dict)
    #: Outputs of type String (connected and recorded outside the float store).
    string_outputs: tuple[str, ...] = ()
    #: The interfaces the FMU offers ("co-simulation", "model-exchange").
    offers: tuple[str, ...] = ("co-simulation",)

    @property
    def native(self) -> bool:
        """True for an FMI 2.0 co-simulation FMU (called through its C functions directly)."""
        return self.fmi_version == "2.0" and self.interface == "cs"


@dataclass(frozen=True)
class Link:
    """A scalar connection ``source`` (component, output) → ``target`` (component, input)."""

    source: tuple[str, str]
    target: tuple[str, str]
    type: str
    origin: str


@dataclass(frozen=True)
class ResolvedEvent:
    """An event bound to value references: at communication point ``index`` set the values."""

    index: int
    time: float
    settings: tuple[tuple[str, VariableInfo, Value], ...]
    origin: str


@dataclass(frozen=True)
class UnfedInput:
    """An input that no connection feeds and that the scenario gives no value on purpose
    (no start value in its parameters or overrides, no event): it keeps ``start`` all run."""

    component: str
    variable: str
    #: The modelDescription's start value (the value the input keeps), None if it declares none.
    start: str | None
    fmu: str

    @property
    def name(self) -> str:
        return f"{self.component}.{self.variable}"

    def as_dict(self) -> dict[str, Any]:
        """What ``run.json`` records of it (``unfed_inputs``)."""
        return {"input": self.name, "keeps": self.start}

    def text(self, fname: str) -> str:
        """The one warning line."""
        keeps = (f"keeps its start value {self.start} from {self.fmu} for the whole run" if self.start is not None
                 else f"has no start value in {self.fmu}, so its value is undefined")
        return (f"{fname}: input {self.name} is unfed: no connection feeds it and the scenario sets no value for it; "
                f"it {keeps} (connect it, or set it on purpose in [components.{self.component}.parameters])")


@dataclass(frozen=True)
class ResolvedInputs:
    """A component's signal table bound to its variables (``[components.NAME].inputs``).

    ``table`` (:class:`~armcosim.scenario.signal_table.SignalTable`) has one column per entry of
    ``variables``; ``linear`` says which are interpolated linearly (the others hold).
    """

    component: str
    variables: tuple[VariableInfo, ...]
    table: Any = field(repr=False, compare=False)
    linear: Any = field(repr=False, compare=False)
    origin: str = ""
    source: str = ""
    interpolation: str = "linear"


@dataclass(frozen=True)
class System:
    """A scenario bound to its FMUs, ready for an :class:`~armcosim.master.Execution`.

    Attributes
    ----------
    scenario : Scenario
    components : tuple of ComponentInfo
    links : tuple of Link
        Scalar connections (vector shorthand expanded).
    algorithm : Algorithm
        The algorithm of ``[experiment].algorithm`` (its ``name`` is the string); it made
        :attr:`plan` and :attr:`component_order`.
    order : tuple of str
        Component order the scenario prefers (``[experiment].order``, else file order):
        the Gauss-Seidel sweep order, the tie-break order for Jacobi.
    events : tuple of ResolvedEvent
    columns : tuple of (str, str)
        Recorded ``(component, variable)`` in column order.
    warnings : tuple of str
        What is allowed but suspicious (a connection from an output without a unit to an
        input with one, a connected output that declares no dependencies, an unfed input);
        logged by :func:`armcosim.master.check_scenario`, printed by ``armcosim validate``.
    unfed : tuple of UnfedInput
        Inputs no connection feeds and the scenario sets no value for (one warning each;
        errors under ``strict``), in component and modelDescription order.
    """

    scenario: Scenario
    components: tuple[ComponentInfo, ...]
    links: tuple[Link, ...]
    algorithm: Algorithm
    order: tuple[str, ...]
    events: tuple[ResolvedEvent, ...]
    columns: tuple[tuple[str, str], ...]
    #: String connections (exchanged at every communication point outside the float store).
    string_links: tuple[Link, ...] = ()
    #: Recorded String variables ``(component, variable)``.
    string_columns: tuple[tuple[str, str], ...] = ()
    inputs: tuple["ResolvedInputs", ...] = ()
    _by_name: Mapping[str, ComponentInfo] = field(default_factory=dict, repr=False, compare=False)
    warnings: tuple[str, ...] = ()
    unfed: tuple[UnfedInput, ...] = ()
    #: Connections from a parameter to a parameter: the target starts with the source's value
    #: and every event that sets the source sets the target too (one truth, in the source).
    parameter_links: tuple[Link, ...] = ()

    def component(self, name: str) -> ComponentInfo:
        """The component called ``name``."""
        return self._by_name[name]

    @cached_property
    def plan(self) -> Plan:
        """The algorithm's :class:`~armcosim.master.algorithms.Plan` of one communication step
        (made once, on first use; what an :class:`~armcosim.master.Execution` runs unless it is
        given another)."""
        return self.algorithm.plan(self)

    @cached_property
    def component_order(self) -> tuple[str, ...]:
        """The algorithm's component order (the plan's and the initial exchange's)."""
        return tuple(self.algorithm.component_order(self))

    @property
    def experiment(self):
        return self.scenario.experiment

    def source_of(self) -> dict[tuple[str, str], tuple[str, str]]:
        """Map each connected input ``(component, input)`` to its source ``(component, output)``."""
        return {lk.target: lk.source for lk in self.links}


# --------------------------------------------------------------------------- reading


def _float_or_none(text: Any) -> float | None:
    if text is None:
        return None
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def _explain_md_failure(fmu_path: Path, e: Exception) -> str:
    """fmpy's reader fails with e.g. ``KeyError: 'ScalarVariable'``: say what is inconsistent."""
    import re as _re
    import zipfile as _zipfile

    text = f"{type(e).__name__}: {e}"
    try:
        with _zipfile.ZipFile(fmu_path) as z:
            head = z.read("modelDescription.xml")[:1 << 20].decode("utf-8", "replace")
    except (OSError, KeyError, _zipfile.BadZipFile):
        return text
    m = _re.search(r"""fmiVersion\s*=\s*["']([^"']*)["']""", head)
    declared = m.group(1) if m else None
    fmi2_vars = "<ScalarVariable" in head
    if declared and declared.startswith("3") and fmi2_vars:
        return (f"it declares fmiVersion=\"{declared}\" but its variables are FMI 2.0 <ScalarVariable> "
                f"elements (an FMI 2.0 modelDescription with a wrong fmiVersion?) ({text})")
    if declared and declared.startswith("2") and not fmi2_vars and "<Float64" in head:
        return (f"it declares fmiVersion=\"{declared}\" but its variables are FMI 3.0 elements ({text})")
    return text


#: The most variables (array elements counted one by one) one FMU may declare: far above a
#: real FMU (ours have a few hundred), far below what a 16 KB file can ask for with one
#: ``<Dimension start="1000000000"/>`` (issue 26). Settable with ``ARMCOSIM_MAX_VARIABLES``.
MAX_VARIABLES = 200_000

#: Value references are ``unsigned int`` (32 bits) in FMI 2.0 and 3.0.
_VR_MAX = (1 << 32) - 1


def _max_variables() -> int:
    text = os.environ.get("ARMCOSIM_MAX_VARIABLES", "").strip()
    return int(text) if text.isdigit() else MAX_VARIABLES


def _refuse_multipliers(md, v3: bool, structural: dict, own: list[str], where: str, fmu_path: Path) -> bool:
    """Problems (added to ``own``) for what a modelDescription could multiply or truncate:
    value references outside 32 bits, and more variables (the product of every array's
    dimensions, summed) than :data:`MAX_VARIABLES`. Checked before anything is expanded."""
    cap = _max_variables()
    total = 0
    bad = False
    for v in md.modelVariables:
        if v3 and v.causality == "independent":
            continue                       # time: not a variable the master exchanges
        try:
            vr = int(v.valueReference)
        except (TypeError, ValueError):
            vr = -1
        if not 0 <= vr <= _VR_MAX:
            own.append(f"{where}: {fmu_path.name}: variable {v.name!r} has valueReference {v.valueReference!r}; "
                       "expected a whole number from 0 to 4294967295 (32 bits)")
            bad = True
            continue
        size = 1
        for d in (v.dimensions if v3 else ()):
            n = d.start
            if n is None:
                sv = structural.get(d.valueReference)
                try:
                    n = int(float(sv.start)) if sv is not None and sv.start is not None else 0
                except (TypeError, ValueError):
                    n = 0
            if int(n) < 0:
                own.append(f"{where}: {fmu_path.name}: variable {v.name!r} has a negative dimension ({n})")
                bad = True
            size *= max(int(n), 0)
            if size > cap:
                break
        total += size
        if total > cap:
            own.append(f"{where}: {fmu_path.name} declares more than {cap} variables (array elements counted "
                       f"one by one; {v.name!r} has {size if size <= cap else f'more than {cap}'}); refused "
                       "(set ARMCOSIM_MAX_VARIABLES to allow more)")
            return True
    return bad


def stop_now(own: list[str], before: int, problems, fmu_path: Path):
    """``None``, or the ScenarioError of the problems added, when the caller collects none."""
    if problems is None and len(own) > before:
        raise ScenarioError(str(fmu_path), own)
    return None


def read_component_info(name: str, fmu_path: Path, *, problems: list[str] | None = None,
                        where: str = "", interface: str | None = None) -> ComponentInfo | None:
    """Read one FMU's modelDescription into a :class:`ComponentInfo` (no instantiation).

    Parameters
    ----------
    name : str
        The instance name.
    fmu_path : path-like
        The FMU (an untrusted archive: checked before it is read).
    problems : list of str, optional
        Problems (not FMI 2.0 or 3.0, the interface not offered, clocks, no binary for this
        platform) are appended here; if None they are raised as one ScenarioError.
    where : str
        Prefix of each problem (the scenario key naming the FMU).
    interface : {"co-simulation", "model-exchange"} or None
        None: co-simulation when the FMU offers it, else model exchange.

    Returns
    -------
    ComponentInfo or None
        None when there were problems (appended to ``problems``).
    """
    from fmpy import read_model_description, sharedLibraryExtension

    own: list[str] = [] if problems is None else problems
    before = len(own)
    fmu_path = Path(fmu_path)
    try:
        names = check_fmu(fmu_path)     # an untrusted archive: checked before fmpy reads it
    except ArchiveError as e:
        own.append(f"{where}: {e}")
        if problems is None:
            raise ScenarioError(str(fmu_path), own) from None
        return None
    try:
        sha256 = sha256_file(fmu_path, "FMU")     # streamed; a file past the archive cap refused by its size
    except FileRefused as e:
        own.append(f"{where}: {e}")
        return stop_now(own, before, problems, fmu_path)
    try:
        md = read_model_description(str(fmu_path), validate=False)
    except Exception as e:  # noqa: BLE001 - any reader failure is a user-facing problem
        own.append(f"{where}: cannot read modelDescription.xml of {fmu_path}: {_explain_md_failure(fmu_path, e)}")
        return None

    def stop():
        if problems is None and len(own) > before:
            raise ScenarioError(str(fmu_path), own)
        return None

    version = md.fmiVersion
    if version not in ("2.0",) and not version.startswith("3."):
        own.append(f"{where}: {fmu_path.name} is FMI {version}; expected an FMI 2.0 or 3.0 FMU")
        return stop()
    v3 = version.startswith("3.")
    offered = [k for k, x in (("co-simulation", md.coSimulation), ("model-exchange", md.modelExchange)) if x]
    if interface is None:
        interface = offered[0] if offered else "co-simulation"
    if not offered:        # e.g. an FMI 3.0 FMU for scheduled execution only (the Reference FMU Clocks)
        only = " (only scheduled execution)" if getattr(md, "scheduledExecution", None) else ""
        own.append(f"{where}: {fmu_path.name} offers neither co-simulation nor model exchange{only}; "
                   "the master runs only those two interfaces")
        return stop()
    if interface not in offered:
        own.append(f"{where}: {fmu_path.name} does not offer {interface}; it offers {offered[0]} "
                   f"(interface = \"{offered[0]}\")")
        if problems is None:
            return stop()
        interface = offered[0]      # go on with what it offers: its other problems are reported too
    kind = md.coSimulation if interface == "co-simulation" else md.modelExchange
    ident = kind.modelIdentifier
    if v3:
        clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
        if clocks:
            own.append(f"{where}: {fmu_path.name} declares clocks ({', '.join(clocks[:4])}); the master runs basic "
                       "FMI 3.0 co-simulation only (no clocks, no event mode, no scheduled execution)")
    platform = "x86_64-linux" if v3 else "linux64"
    lib = f"binaries/{platform}/{ident}{sharedLibraryExtension}"
    if lib not in names:
        have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        own.append(f"{where}: {fmu_path.name} has no binary for this platform ({lib}); "
                   f"it has: {', '.join(have) or 'none'}")

    variables: dict[str, VariableInfo] = {}
    elements: dict[int, tuple[str, int, int, int]] = {}
    by_vr: dict[int, list[str]] = {}  # FMI 3.0: value reference -> element names
    by_md_var: dict[int, list[str]] = {}
    structural = {v.valueReference: v for v in md.modelVariables}
    if _refuse_multipliers(md, v3, structural, own, where, fmu_path):
        return stop_now(own, before, problems, fmu_path)
    for v in md.modelVariables:
        dt = v.declaredType
        unit = v.unit or (getattr(dt, "unit", None) if dt is not None else None)
        vmin = v.min if v.min is not None else (getattr(dt, "min", None) if dt is not None else None)
        vmax = v.max if v.max is not None else (getattr(dt, "max", None) if dt is not None else None)
        items = _enumeration_items(dt) if v.type == "Enumeration" else ()
        if v3:
            typ = FMI3_TYPES.get(v.type)
            if typ is None or v.causality == "independent":
                continue
            shape = []
            for d in v.dimensions:
                if d.start is not None:
                    shape.append(int(d.start))
                else:
                    sv = structural.get(d.valueReference)
                    shape.append(int(float(sv.start)) if sv is not None and sv.start is not None else 0)
            size = int(np.prod(shape)) if shape else 1
            starts = None if v.start is None else (str(v.start).split() if shape and typ != "String" else
                                                   [str(v.start)])
            names = []
            for off in range(size):
                if shape:
                    idx = np.unravel_index(off, shape)
                    ename = f"{v.name}[{','.join(str(i + 1) for i in idx)}]"
                else:
                    ename = v.name
                k = len(elements)
                elements[k] = (v.type, int(v.valueReference), off, size)
                start = None
                if starts:
                    start = starts[off] if off < len(starts) else starts[-1]
                variables[ename] = VariableInfo(
                    name=ename, vr=k, type=typ, causality=v.causality or "local",
                    variability=v.variability or ("continuous" if typ == "Real" else "discrete"),
                    initial=v.initial, unit=unit, start=start, min=_float_or_none(vmin), max=_float_or_none(vmax),
                    description=v.description, fmi_type=v.type, items=items)
                names.append(ename)
            by_vr[int(v.valueReference)] = names
            by_md_var[id(v)] = names
        else:
            if v.type not in EXCHANGED_TYPES:
                continue
            vr = int(v.valueReference)
            variables[v.name] = VariableInfo(
                name=v.name, vr=vr, type=v.type, causality=v.causality or "local",
                variability=v.variability or ("continuous" if v.type == "Real" else "discrete"),
                initial=v.initial, unit=unit, start=None if v.start is None else str(v.start),
                min=_float_or_none(vmin), max=_float_or_none(vmax), description=v.description, fmi_type=v.type,
                items=items)
            elements[vr] = (v.type, vr, 0, 1)
            by_md_var[id(v)] = [v.name]
    inputs = [n for n, v in variables.items() if v.causality == "input"]
    outputs, deps, declared, strings = [], {}, {}, []
    listed = {}
    for u in md.outputs:
        for n in by_md_var.get(id(u.variable), []):
            listed[n] = u
    for n, v in variables.items():
        if v.causality != "output":
            continue
        if v.type == "String":
            strings.append(n)
            continue
        outputs.append(n)
        u = listed.get(n)
        if u is None or u.dependencies is None:
            deps[n] = tuple(inputs)
            declared[n] = False
        else:
            deps[n] = tuple(e for d in u.dependencies if d.causality == "input"
                            for e in by_md_var.get(id(d), [d.name]))
            declared[n] = True
    me = interface == "model-exchange"
    stop()
    return ComponentInfo(
        name=name, fmu_path=fmu_path.resolve(), sha256=sha256, guid=md.guid,
        model_identifier=ident, model_name=md.modelName, generation_tool=md.generationTool,
        variables=MappingProxyType(variables), outputs=tuple(outputs),
        dependencies=MappingProxyType(deps), declared=MappingProxyType(declared),
        fmi_version="3.0" if v3 else "2.0", interface="me" if me else "cs",
        elements=MappingProxyType(elements),
        n_states=md.numberOfContinuousStates if me else 0,
        state_names=tuple(d.variable.derivative.name if d.variable.derivative is not None else d.variable.name
                          for d in md.derivatives) if me else (),
        n_event_indicators=(md.numberOfEventIndicators or 0) if me else 0,
        needs_completed_integrator_step=bool(getattr(kind, "needsCompletedIntegratorStep", True)) if me else False,
        can_get_set_state=bool(getattr(kind, "canGetAndSetFMUstate", False)),
        string_outputs=tuple(strings), offers=tuple(offered))


# --------------------------------------------------------------------------- helpers

_INDEX_RE = re.compile(r"^(.*)\[([0-9, ]+)\]$")


def expand(info: ComponentInfo, variable: str) -> list[str] | None:
    """Names a reference stands for: ``[variable]`` if it exists, else its elements
    ``variable[1]``, ``variable[2]``, ... in index order; ``None`` if neither exists."""
    if variable in info.variables:
        return [variable]
    elems = []
    for n in info.variables:
        m = _INDEX_RE.match(n)
        if m and m.group(1) == variable:
            elems.append((tuple(int(i) for i in m.group(2).split(",")), n))
    if not elems:
        return None
    return [n for _, n in sorted(elems)]


def _candidates(info: ComponentInfo, pred=None) -> list[str]:
    names = [n for n, v in info.variables.items() if pred is None or pred(v)]
    bases = {m.group(1) for n in names if (m := _INDEX_RE.match(n))}
    return names + sorted(bases)


def _suggest_or_list(name: str, info: ComponentInfo, causality: str, pred=None, what: str | None = None) -> str:
    """The nearest port of that causality (or that ``pred`` accepts, ``causality`` then naming
    them), or, when none is close, the list of them (called ``what``, default ``causality + "s"``)."""
    cands = _candidates(info, pred or (lambda v: v.causality == causality))
    hint = suggest(name, cands)
    if hint:
        return hint
    bases = {m.group(1) for n in cands if (m := _INDEX_RE.match(n))}
    ports = sorted(b for b in bases) + [n for n in cands if not _INDEX_RE.match(n) and n not in bases]
    shown = ", ".join(ports[:25]) + (f", ... ({len(ports)} in all)" if len(ports) > 25 else "")
    return f"; its {what or causality + 's'}: {shown or '(none)'}"


def _range_text(v: VariableInfo) -> str:
    if v.min is not None and v.max is not None:
        return f" in [{v.min:g}, {v.max:g}] (min/max from modelDescription)"
    if v.min is not None:
        return f" >= {v.min:g} (min from modelDescription)"
    if v.max is not None:
        return f" <= {v.max:g} (max from modelDescription)"
    return ""


#: Integer types and their ranges: fmi2Integer (and enumerations) are C ``int``, 32 bits.
_INT_RANGE = {"Integer": (-2 ** 31, 2 ** 31 - 1), "Enumeration": (-2 ** 31, 2 ** 31 - 1)}


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:12]}...{text[-6:]} (an integer of {len(text)} digits)"


def _type_text(v: VariableInfo) -> str:
    return v.type if (v.fmi_type or v.type) == v.type else f"{v.type} ({v.fmi_type})"


def _enumeration_items(declared) -> tuple:
    """``((value, name), ...)`` of an EnumerationType (values as integers); () if unknown."""
    out = []
    for it in getattr(declared, "items", None) or ():
        try:
            out.append((int(it.value), str(it.name)))
        except (TypeError, ValueError):
            return ()
    return tuple(out)


def check_value(v: VariableInfo, value: Any) -> str | None:
    """``None`` if ``value`` fits variable ``v`` (type and min/max), else what was expected vs got."""
    t = v.type
    ok = {
        "Real": isinstance(value, (int, float)) and not isinstance(value, bool),
        "Integer": isinstance(value, int) and not isinstance(value, bool),
        "Enumeration": isinstance(value, int) and not isinstance(value, bool),
        "Boolean": isinstance(value, bool),
        "String": isinstance(value, str),
    }.get(t, False)
    expected = f"expected {_TYPE_WORD.get(t, t)}{_range_text(v) if t in ('Real', 'Integer', 'Enumeration') else ''}"
    if not ok:
        return f"{expected}, got {value!r}"
    if t == "String" and "\0" in value:
        return (f"expected a string without NUL characters (FMI passes a String as a C string: it would "
                f"arrive cut at the NUL), got {value!r}")
    if t in ("Real", "Integer", "Enumeration"):
        if isinstance(value, int) and t in _INT_RANGE and (v.fmi_type or t) in _INT_RANGE:  # FMI 3.0 ints below
            lo, hi = _INT_RANGE[t]
            if not lo <= value <= hi:
                return (f"{expected}, got {_short(value)}: outside the range of the FMI {t} type "
                        f"[{lo}, {hi}] (it would wrap around, not arrive)")
        try:
            x = float(value)
        except OverflowError:
            return f"{expected}, got {_short(value)}: too large for a 64-bit float"
        if not math.isfinite(x):
            return f"{expected}, got {value!r}"
        if (v.min is not None and x < v.min) or (v.max is not None and x > v.max):
            return f"{expected}, got {value!r}"
        if t == "Enumeration" and v.items and value not in {i for i, _ in v.items}:
            shown = ", ".join(f"{i} ({n})" for i, n in v.items[:8]) + (", ..." if len(v.items) > 8 else "")
            return f"expected one of the items of its enumeration type: {shown}; got {value!r}"
        lo_hi = INT_RANGE.get(v.fmi_type or t) if t == "Integer" else None
        if lo_hi and not lo_hi[0] <= value <= lo_hi[1]:
            return f"expected {_TYPE_WORD[t]} of type {v.fmi_type or t} in [{lo_hi[0]}, {lo_hi[1]}], got {value!r}"
        if v.fmi_type == "Float32" and abs(x) > 3.4028234663852886e38:
            return f"expected a float of type Float32 (|x| <= 3.4e38), got {value!r}"
    return None


def _event_settable(v: VariableInfo) -> bool:
    """What an event may set: a tunable parameter or an input (a connected input is refused later)."""
    return (v.causality == "parameter" and v.variability == "tunable") or v.causality == "input"


def _settable_at_init(v: VariableInfo) -> bool:
    if v.variability == "constant" or v.causality in ("calculatedParameter", "independent"):
        return False
    if v.causality in ("parameter", "input"):
        return True
    return v.initial in ("exact", "approx")


def _unfed_inputs(scenario: Scenario, infos: Mapping[str, ComponentInfo], fed: Mapping[tuple[str, str], str],
                  events: Sequence[tuple[int, float, tuple, str]]) -> list[UnfedInput]:
    """Inputs that no connection feeds and the scenario gives no value on purpose.

    On purpose is a start value in the component's ``parameters`` (or an override) or a
    value set by an event; anything else keeps the FMU's start value unnoticed.
    """
    by_event = {(c, v.name) for _, _, settings, _ in events for c, v, _ in settings}
    unfed = []
    for comp in scenario.components:
        info = infos.get(comp.name)
        if info is None:
            continue
        given = {v.name for v, _, _ in info.start_values}
        for name, v in info.variables.items():
            if v.causality != "input" or v.type not in EXCHANGED_TYPES:
                continue
            key = (comp.name, name)
            if key in fed or name in given or key in by_event:
                continue
            unfed.append(UnfedInput(comp.name, name, v.start, info.fmu_path.name))
    return unfed


def typed_start(v: VariableInfo) -> Value | None:
    """The modelDescription start value of ``v`` as the Python value a scenario would give."""
    text = v.start
    if text is None:
        return None
    if v.type == "Boolean":
        return str(text).strip().lower() in ("true", "1")
    if v.type in ("Integer", "Enumeration"):
        return int(text)
    if v.type == "Real":
        return float(text)
    return str(text)


def _parameter_links(conn, si: ComponentInfo, ti: ComponentInfo, srcs, tgts, bound, fed, add) -> list[Link]:
    """Check a connection from parameters of ``si`` to parameters of ``ti`` (one truth: the
    target takes the source's value); the links made, ``bound`` updated."""
    sc, tc = si.name, ti.name
    out = []
    for s, t in zip(srcs, tgts):
        vs, vt = si.variables[s], ti.variables[t]
        if vt.causality != "parameter":
            add(f"{conn.origin}.to", f"{tc}.{t} has causality '{vt.causality}'; a connection from a parameter "
                                     f"({sc}.{s}) goes to a parameter, whose value it gives")
            continue
        if vs.type != vt.type:
            add(conn.origin, f"type mismatch: {sc}.{s} is {_type_text(vs)}, {tc}.{t} is {_type_text(vt)}; expected "
                             "the same type on both sides")
            continue
        if vs.unit and vt.unit and vs.unit != vt.unit:
            add(conn.origin, f"unit mismatch: {sc}.{s} is in '{vs.unit}', {tc}.{t} expects '{vt.unit}'")
            continue
        key = (tc, t)
        if key in bound or key in fed:
            by = bound[key].origin if key in bound else fed[key]
            add(conn.origin, f"{tc}.{t} already takes its value from {by}; one source only")
            continue
        lk = Link((sc, s), key, vs.type, conn.origin)
        bound[key] = lk
        out.append(lk)
    return out


def _bind_start_values(infos: dict[str, ComponentInfo], bindings: Sequence[Link], add) -> dict[str, ComponentInfo]:
    """Each bound parameter starts with its source's value (the scenario's, else the FMU's
    start); setting it in the scenario too would state the value twice: refused."""
    extra: dict[str, list] = {}
    for lk in bindings:
        si, ti = infos[lk.source[0]], infos[lk.target[0]]
        vs, vt = si.variables[lk.source[1]], ti.variables[lk.target[1]]
        own = [origin for v, _, origin in ti.start_values if v.name == vt.name]
        if own:
            add(own[0], f"{ti.name}.{vt.name} takes its value from {si.name}.{vs.name} ({lk.origin}); set "
                        f"{si.name}.{vs.name} instead (one value in one place)")
            continue
        given = [value for v, value, _ in si.start_values if v.name == vs.name]
        value = given[0] if given else typed_start(vs)
        if value is None:
            add(lk.origin, f"{si.name}.{vs.name} has no value (no start value in {si.fmu_path.name}, none in the "
                           f"scenario) to give to {ti.name}.{vt.name}")
            continue
        problem = check_value(vt, value)
        if problem:
            add(lk.origin, f"{ti.name}.{vt.name} cannot take the value of {si.name}.{vs.name}: {problem}")
            continue
        extra.setdefault(ti.name, []).append((vt, value, f"{lk.origin} (from {si.name}.{vs.name})"))
    return {name: (replace(info, start_values=info.start_values + tuple(extra[name])) if name in extra else info)
            for name, info in infos.items()}


def _bound_event_settings(settings, bindings: Sequence[Link], infos, ev, add) -> list:
    """An event that sets a bound parameter's source sets the parameter too (same value, same time)."""
    out = []
    for c, v, value in settings:
        for lk in bindings:
            if lk.source != (c, v.name):
                continue
            ti = infos[lk.target[0]]
            vt = ti.variables[lk.target[1]]
            if not (vt.causality == "parameter" and vt.variability == "tunable"):
                add(ev.origin, f"{c}.{v.name} changes at t = {ev.time:g} s but {ti.name}.{vt.name}, which takes its "
                               f"value ({lk.origin}), is not tunable (variability '{vt.variability}'): it could not "
                               "follow")
                continue
            out.append((ti.name, vt, value))
    return out


# --------------------------------------------------------------------------- resolve


def _vector_hint(info: ComponentInfo, name: str) -> str | None:
    """For a scalar value given to a vector's base name (``kp = 225`` where the FMU has
    ``kp[1]``, ``kp[2]``): what to write instead; None if ``name`` is not such a base name."""
    elems = [v for v in info.variables if v.startswith(name + "[") and v.endswith("]")]
    if not elems:
        return None
    shown = ", ".join(elems[:4]) + (", ..." if len(elems) > 4 else "")
    return (f"'{name}' is a vector in {info.fmu_path.name} ({shown}); expected a list of {len(elems)} "
            f"values ({name} = [...]) or one element ({elems[0]} = ...)")


def _is_override(origin: str) -> bool:
    return origin.startswith("override")


def _resolve_input_tables(scenario: Scenario, infos: Mapping[str, ComponentInfo], fed: dict, add,
                          warnings: list[str]) -> list["ResolvedInputs"]:
    """Read each component's signal table and bind its columns to inputs no connection feeds.

    Each column must name an input of the component (Real, Integer, Enumeration or Boolean) in the
    FMU's unit when the header gives one, with values within its type and min/max; the inputs it
    feeds are entered in ``fed`` (so a connection, a start value or an event on them is refused).
    """
    import numpy as np

    out = []
    for comp in scenario.components:
        spec = getattr(comp, "inputs", None)
        info = infos.get(comp.name)
        if spec is None or info is None:
            continue
        try:
            table = spec.read()
        except ValueError as e:
            for line in str(e).splitlines():
                add(spec.origin, line)
            continue
        except ArmCosimError as e:       # refused file (missing, not regular, too large)
            add(spec.origin, str(e))
            continue
        variables, linear = [], []
        ok = True
        for j, (name, unit) in enumerate(zip(table.columns, table.units)):
            v = info.variables.get(name)
            col = f"{spec.label}: column {name!r}"
            if v is None:
                add(spec.origin, f"{col}: {info.fmu_path.name} ({comp.name}) has no variable '{name}'"
                                 f"{_suggest_or_list(name, info, 'input', lambda x: x.causality == 'input')}")
                ok = False
                continue
            if v.causality != "input":
                add(spec.origin, f"{col}: {comp.name}.{name} has causality '{v.causality}'; expected an input")
                ok = False
                continue
            if v.type not in NUMERIC_TYPES:
                add(spec.origin, f"{col}: {comp.name}.{name} is {_type_text(v)}; a signal table drives Real, "
                                 "Integer, Enumeration and Boolean inputs")
                ok = False
                continue
            if unit is not None and unit != (v.unit or ""):
                add(spec.origin, f"{col}: in '{unit}', but {comp.name}.{name} is in '{v.unit or '(no unit)'}'")
                ok = False
                continue
            x = table.values[:, j]
            for value in (float(x.min()), float(x.max())):
                if v.type == "Real":
                    problem = check_value(v, value)
                elif v.type == "Boolean":
                    bad = x[(x != 0.0) & (x != 1.0)]
                    problem = f"{float(bad[0])!r} for a Boolean; expected 0 or 1" if bad.size else None
                else:
                    problem = check_value(v, int(value)) if value.is_integer() else None   # (whole: below)
                if problem:
                    add(spec.origin, f"{col}: {problem}")
                    ok = False
                    break
            if v.type in ("Integer", "Enumeration") and not np.array_equal(x, np.round(x)):
                r = int(np.flatnonzero(x != np.round(x))[0])
                add(spec.origin, f"{col}: row {r + 1} has {float(x[r])!r} for {_type_text(v)} {comp.name}.{name}; "
                                 "expected whole numbers")
                ok = False
            key = (comp.name, name)
            if key in fed:
                add(spec.origin, f"{col}: input {comp.name}.{name} is already fed by {fed[key]}; an input "
                                 "takes one source (a connection or a signal table)")
                ok = False
                continue
            fed[key] = f"{spec.origin} ({spec.label})"
            variables.append(v)
            linear.append(spec.interpolation == "linear" and v.type == "Real" and v.variability != "discrete")
        if not ok:
            continue
        exp = scenario.experiment
        t = table.time
        if t[0] > exp.start + 1e-9 * exp.step or t[-1] < exp.stop - 1e-9 * exp.step:
            warnings.append(f"{scenario.path.name}: {spec.origin}: {spec.label} covers t = {t[0]:g} .. {t[-1]:g} s, "
                            f"the run {exp.start:g} .. {exp.stop:g} s: the first and last rows are held outside it")
        out.append(ResolvedInputs(component=comp.name, variables=tuple(variables), table=table,
                                  linear=np.array(linear, dtype=bool), origin=spec.origin, source=spec.label,
                                  interpolation=spec.interpolation))
    return out


def apply_vector_rule(info: ComponentInfo, settings, add) -> list:
    """The one vector rule, for parameters, overrides and events.

    * a scalar given to a vector's base name applies to every element (``kp = 5`` sets
      ``kp[1]`` and ``kp[2]``);
    * a list must have the vector's length (``kp = [100.0]`` for a 2-vector is an error);
    * a vector and one of its elements set in the same place (``kp = [..]`` with
      ``"kp[1]" = 100``; two ``--set``) is an error; an override (``--set``) replaces
      what the scenario file sets.

    Returns the settings expanded to scalar variables; problems go to ``add(origin, text)``.
    """
    from dataclasses import replace as _replace

    out = []
    for s in settings:
        if s.variable not in info.variables:
            elems = expand(info, s.variable)
            if elems is not None and not s.vector:         # scalar on a vector's base name
                out += [_replace(s, variable=e, vector=0) for e in elems]
                continue
        if s.vector:
            m = _INDEX_RE.match(s.variable)
            base = m.group(1) if m else s.variable
            elems = expand(info, base)
            if elems is not None and elems != [base] and len(elems) != s.vector:
                if s.variable.endswith("[1]"):
                    shown = ", ".join(elems[:4]) + (", ..." if len(elems) > 4 else "")
                    add(s.origin[:-3] if s.origin.endswith("[1]") else s.origin,
                        f"a list of {s.vector} value{'s' if s.vector != 1 else ''} for '{base}', which has "
                        f"{len(elems)} elements in {info.fmu_path.name} ({shown}); expected {len(elems)} values, "
                        f"or one number for every element")
                continue
        out.append(s)
    # one place per variable: an override replaces the file; two in the same place clash
    by_var: dict[str, object] = {}
    for s in out:
        prev = by_var.get(s.variable)
        if prev is None:
            by_var[s.variable] = s
        elif _is_override(s.origin) and not _is_override(prev.origin):
            by_var[s.variable] = s
        elif _is_override(prev.origin) and not _is_override(s.origin):
            continue
        else:
            add(s.origin, f"'{s.variable}' is also set by {_setting_place(prev, s)}; set the vector or its "
                          f"element, not both")
    return list(by_var.values())


def _setting_place(s, other) -> str:
    """Where setting ``s`` was written, told apart from ``other``: an element of a list is named by
    the list (``parameters.kp = [...]``), so that ``kp`` and ``"kp[1]"`` do not both read ``kp[1]``."""
    import re as _re

    if s.vector or s.origin == other.origin:
        base = _re.sub(r"\[\d+\]$", "", s.origin)
        return f"{base} = [...] (the whole vector)" if s.vector else f"{base} (the whole vector)"
    return s.origin


def resolve(scenario: Scenario) -> System:
    """Bind a scenario to its FMUs' modelDescriptions and check everything that needs them.

    Parameters
    ----------
    scenario : Scenario
        From :func:`armcosim.load_scenario`.

    Returns
    -------
    System

    Raises
    ------
    ScenarioError
        All problems at once: unknown variables (nearest name suggested), wrong
        causality, type or unit mismatches, an input fed twice, parameter values of
        the wrong type or outside min/max, events on variables that are not
        tunable, and algebraic loops under Jacobi.
    """
    fname = scenario.path.name
    problems: list[str] = []

    from ..scenario.lines import line_of as _line_of

    def add(where: str, what: str) -> None:
        line = _line_of(getattr(scenario, "lines", None), where)
        problems.append(f"{fname}: line {line}: {where}: {what}" if line else f"{fname}: {where}: {what}")

    def accepted(s: Setting, v: VariableInfo, refusal: str | None) -> bool:
        """Whether ``s`` may set ``v``: ``refusal`` (why not) or a bad value is the problem added."""
        problem = refusal or check_value(v, s.value)
        if problem:
            add(s.origin, problem)
        return not problem

    infos: dict[str, ComponentInfo] = {}
    for comp in scenario.components:
        info = read_component_info(comp.name, comp.fmu_path, problems=problems,
                                   where=f"{fname}: [components.{comp.name}].fmu",
                                   interface=getattr(comp, "interface", None))
        if info is None:
            continue
        solver = dict(getattr(comp, "solver", None) or {})
        if solver and info.interface != "me":
            add(f"[components.{comp.name}].solver", f"{info.fmu_path.name} runs as co-simulation (it steps itself); "
                                                   "a solver is only used for a model-exchange component")
        if info.interface == "me":
            info = replace(info, solver=MappingProxyType(solver))
        starts = []
        for s in apply_vector_rule(info, comp.parameters, add):
            v = info.variables.get(s.variable)
            if v is None:
                add(s.origin, f"{info.fmu_path.name} has no variable '{s.variable}'"
                              f"{_suggest_or_list(s.variable, info, 'settable variable', _settable_at_init)}")
                continue
            refusal = None if _settable_at_init(v) else (
                f"'{s.variable}' has causality '{v.causality}' and variability '{v.variability}'; expected a "
                "parameter, an input or a variable with initial exact/approx (a value the FMU lets the master set)")
            if accepted(s, v, refusal):
                starts.append((v, s.value, s.origin))
        infos[comp.name] = replace(info, start_values=tuple(starts), step_multiple=comp.step_multiple)

    # ---- connections
    links: list[Link] = []
    fed: dict[tuple[str, str], str] = {}
    bindings: list[Link] = []                   # parameter -> parameter: the target takes the source's value
    bound: dict[tuple[str, str], Link] = {}
    warnings: list[str] = []
    undeclared: dict[str, list[str]] = {}
    for conn in scenario.connections:
        sc, sv, tc, tv = conn.source_component, conn.source_variable, conn.target_component, conn.target_variable
        si, ti = infos.get(sc), infos.get(tc)
        if si is None or ti is None:
            continue
        srcs = expand(si, sv)
        tgts = expand(ti, tv)
        ok = True
        if srcs is None:
            add(f"{conn.origin}.from", f"{si.fmu_path.name} ({sc}) has no variable '{sv}'"
                                       f"{_suggest_or_list(sv, si, 'output')}")
            ok = False
        if tgts is None:
            add(f"{conn.origin}.to", f"{ti.fmu_path.name} ({tc}) has no variable '{tv}'"
                                     f"{_suggest_or_list(tv, ti, 'input')}")
            ok = False
        if not ok:
            continue
        if len(srcs) != len(tgts):
            add(conn.origin, f"'{conn.source}' has {len(srcs)} element(s) ({', '.join(srcs)}) but '{conn.target}' "
                             f"has {len(tgts)} ({', '.join(tgts)}); expected the same number")
            continue
        unit_warned = False
        if all(si.variables[s].causality == "parameter" for s in srcs):
            bindings += _parameter_links(conn, si, ti, srcs, tgts, bound, fed, add)
            continue
        for s, t in zip(srcs, tgts):
            vs, vt = si.variables[s], ti.variables[t]
            if vs.causality != "output":
                add(f"{conn.origin}.from", f"{sc}.{s} has causality '{vs.causality}'; expected an output as a "
                                           "connection source")
                ok = False
            if vt.causality != "input":
                add(f"{conn.origin}.to", f"{tc}.{t} has causality '{vt.causality}'; expected an input as a "
                                         "connection target")
                ok = False
            if not ok:
                break
            if vs.type not in EXCHANGED_TYPES or vs.type != vt.type:
                add(conn.origin, f"type mismatch: {sc}.{s} is {_type_text(vs)}, {tc}.{t} is {_type_text(vt)}; expected "
                                 f"the same type (Real, Integer, Enumeration, Boolean or String) on both sides")
                continue
            if vs.unit and vt.unit and vs.unit != vt.unit:
                add(conn.origin, f"unit mismatch: {sc}.{s} is in '{vs.unit}', {tc}.{t} expects '{vt.unit}'")
                continue
            if bool(vs.unit) != bool(vt.unit) and not unit_warned and vs.type == "Real":
                unit_warned = True
                has, lacks = ((f"{tc}.{t}", vt.unit), f"{sc}.{s}") if vt.unit else ((f"{sc}.{s}", vs.unit), f"{tc}.{t}")
                line = getattr(scenario, "lines", None) and _line_of(scenario.lines, conn.origin)
                at = f"{fname}: line {line}" if line else fname
                warnings.append(f"{at}: {conn.origin}: {lacks} declares no "
                                f"unit, {has[0]} is in '{has[1]}'; the value is passed unchanged: check that it "
                                f"is in '{has[1]}'")
            if vs.causality == "output" and not si.declared.get(s, True):
                lst = undeclared.setdefault(sc, [])
                if s not in lst:
                    lst.append(s)
            key = (tc, t)
            if key in bound:
                add(conn.origin, f"{tc}.{t} takes its value from {bound[key].origin}; one source only")
                continue
            if key in fed:
                add(conn.origin, f"input {tc}.{t} is already fed by {fed[key]}; an input takes exactly one "
                                 "connection")
                continue
            fed[key] = f"{conn.origin} (from {sc}.{s})"
            links.append(Link((sc, s), (tc, t), vs.type, conn.origin))
    inputs = _resolve_input_tables(scenario, infos, fed, add, warnings)
    for key, by in fed.items():
        info = infos.get(key[0])
        if info is None:
            continue
        for v, _, origin in info.start_values:
            if v.name == key[1]:
                add(origin, f"{key[0]}.{key[1]} is fed by {by}, so a start value here would be overwritten; "
                            "remove one of them")

    infos = _bind_start_values(infos, bindings, add)

    # ---- events
    events: list[tuple[int, float, tuple, str]] = []
    set_at: dict[tuple[int, str, str], str] = {}
    for ev in scenario.events:
        settings = []
        expanded = []
        for cname in dict.fromkeys(s.component for s in ev.settings):
            info = infos.get(cname)
            if info is not None:
                expanded += apply_vector_rule(info, [s for s in ev.settings if s.component == cname], add)
        for s in expanded:
            info = infos[s.component]
            v = info.variables.get(s.variable)
            if v is None:
                hint = suggest(s.variable, _candidates(info)) or _suggest_or_list(
                    s.variable, info, "input", _event_settable, what="tunable parameters and inputs")
                add(s.origin, f"{info.fmu_path.name} ({s.component}) has no variable '{s.variable}'{hint}")
                continue
            first = set_at.setdefault((ev.index, s.component, v.name), s.origin)
            if first != s.origin:
                add(s.origin, f"{s.component}.{v.name} is also set at t = {ev.time:g} s by {first}; two "
                              "events at one time on one variable would apply in file order: merge them")
                continue
            if (s.component, v.name) in bound:
                lk = bound[(s.component, v.name)]
                add(s.origin, f"{s.component}.{v.name} takes its value from {lk.source[0]}.{lk.source[1]} "
                              f"({lk.origin}); set that instead (the event then changes both)")
                continue
            tunable = v.causality == "parameter" and v.variability == "tunable"
            free_input = v.causality == "input" and (s.component, v.name) not in fed
            refusal = None
            if not (tunable or free_input):
                why = (f"it is fed by {fed[(s.component, v.name)]}" if (s.component, v.name) in fed else
                       f"it has causality '{v.causality}' and variability '{v.variability}'")
                refusal = (f"cannot change {s.component}.{v.name} during the run: {why}; expected a tunable "
                           "parameter or an input that no connection feeds")
            if accepted(s, v, refusal):
                settings.append((s.component, v, s.value))
        settings += _bound_event_settings(settings, bindings, infos, ev, add)
        events.append((ev.index, ev.time, tuple(settings), ev.origin))

    # ---- recorded columns
    columns: list[tuple[str, str]] = []
    string_columns: list[tuple[str, str]] = []
    if scenario.output.variables is None:
        for comp in scenario.components:
            if comp.name in infos:
                columns += [(comp.name, o) for o in infos[comp.name].outputs]
                string_columns += [(comp.name, o) for o in infos[comp.name].string_outputs]
    else:
        for j, ref in enumerate(scenario.output.variables, start=1):
            c, var = ref.split(".", 1)
            info = infos.get(c)
            if info is None:
                continue
            names = expand(info, var)
            if names is None:
                add(f"[output].variables[{j}]", f"{info.fmu_path.name} ({c}) has no variable '{var}'"
                                                f"{suggest(var, _candidates(info))}")
                continue
            for n in names:
                if info.variables[n].type == "String":
                    if (c, n) not in string_columns:
                        string_columns.append((c, n))
                elif info.variables[n].type not in NUMERIC_TYPES:
                    add(f"[output].variables[{j}]", f"{c}.{n} is a {info.variables[n].type}; expected a "
                                                    "variable of type Real, Integer, Enumeration, Boolean or String")
                elif (c, n) not in columns:
                    columns.append((c, n))
    summary = scenario.metadata.get("summary")
    if isinstance(summary, (list, tuple)):
        for j, ref in enumerate(summary, start=1):
            c, var = ref.split(".", 1)
            if c in infos and expand(infos[c], var) is None:
                add(f"[metadata].summary[{j}]", f"{infos[c].fmu_path.name} ({c}) has no variable '{var}'"
                                                f"{suggest(var, _candidates(infos[c]))}")

    unfed = _unfed_inputs(scenario, infos, fed, events)
    for u in unfed:
        if u.start is None:     # nothing says what it holds: refused, not warned
            add(f"[components.{u.component}]", f"input '{u.variable}' has no start value in {u.fmu} and no "
                                                "connection feeds it, so its value would be undefined; connect it "
                                                f"or set it in [components.{u.component}.parameters]")
    if problems:
        raise ScenarioError(str(scenario.path), problems)
    warnings += [u.text(fname) for u in unfed]
    for c, outs in undeclared.items():
        warnings.append(f"{fname}: [components.{c}] ({infos[c].fmu_path.name}): connected output"
                        f"{'s' if len(outs) > 1 else ''} {', '.join(outs)} declare{'' if len(outs) > 1 else 's'} no "
                        "dependencies in ModelStructure, so FMI says it may depend on every input: the master "
                        "assumes direct feedthrough (ordering, algebraic-loop checks); declare the dependencies "
                        "in the modelDescription if that is not so")

    algorithm = get_algorithm(scenario.experiment.algorithm)
    comps = tuple(infos[c.name] for c in scenario.components)
    base_order = scenario.experiment.order or tuple(c.name for c in scenario.components)
    string_links = tuple(lk for lk in links if lk.type == "String")
    links = [lk for lk in links if lk.type != "String"]
    system = System(scenario=scenario, components=comps, links=tuple(links), algorithm=algorithm,
                    order=tuple(base_order), events=tuple(ResolvedEvent(*e) for e in events),
                    columns=tuple(columns), string_links=string_links, string_columns=tuple(string_columns),
                    inputs=tuple(inputs),
                    _by_name=MappingProxyType({c.name: c for c in comps}), warnings=tuple(warnings),
                    unfed=tuple(unfed), parameter_links=tuple(bindings))
    loop_problems = algorithm.check(system)
    if loop_problems:
        raise ScenarioError(str(scenario.path), [f"{fname}: {p}" for p in loop_problems])
    return system
