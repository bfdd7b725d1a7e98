"""A scenario's components in plain values, for the papers' monolithic references.

The references are independent oracles: they read the same
:class:`~armcosim.scenario.Scenario` the master runs (the one reader, FMUs found on the one
search path) and the FMUs' modelDescription start values, never the master's code. This
module does that part once for every paper: each component's role from its model name,
its parameters (start values, then the scenario's settings, vectors expanded as
:func:`armcosim.master.resolve` expands them) and the timed events.
"""
from __future__ import annotations

import os
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..scenario import Scenario, load_scenario

__all__ = ["RoleValues", "element_names", "initial_value", "role_values", "scenario_of", "start_values"]


def initial_value(info, name: str) -> Any:
    """The value variable ``name`` of a resolved component (``ComponentInfo``) starts with: the
    scenario's setting, else the modelDescription's start (Boolean as bool, else float); None where
    there is neither, or a start that is no number."""
    for var, value, _origin in info.start_values:
        if var.name == name:
            return value
    v = info.variables.get(name)
    if v is None or v.start is None:
        return None
    if v.type == "Boolean":
        return str(v.start).strip().lower() in ("true", "1")
    try:
        return float(v.start)
    except ValueError:
        return None


def start_values(fmu: str | os.PathLike) -> tuple[dict[str, Any], str]:
    """The parameters' start values of an FMU's modelDescription, and its model name.

    Parameters
    ----------
    fmu : path-like
        The FMU file.

    Returns
    -------
    tuple of (dict, str)
        ``{name: value}`` (Real as float, Integer as int, Boolean as bool) and ``modelName``.
    """
    from fmpy import read_model_description
    md = read_model_description(str(fmu))
    out = {}
    for v in md.modelVariables:
        if v.causality == "parameter" and v.start is not None:
            out[v.name] = {"Real": float, "Integer": int, "Boolean": lambda s: str(s).lower() in ("true", "1")}[v.type](v.start)
    return out, md.modelName


def element_names(variable: str, known: Collection[str]) -> list[str]:
    """The scalar variables a setting of ``variable`` sets.

    A vector's base name given one value (``kp = 5``) sets every element, as
    :func:`armcosim.master.resolve` does; any other name sets itself.

    Parameters
    ----------
    variable : str
        The variable as the scenario names it (``kp``, ``kp[1]``, ``m_a``).
    known : collection of str
        The component's scalar variable names.

    Returns
    -------
    list of str
    """
    if variable in known or f"{variable}[1]" not in known:
        return [variable]
    n = 1
    while f"{variable}[{n + 1}]" in known:
        n += 1
    return [f"{variable}[{i}]" for i in range(1, n + 1)]


@dataclass
class RoleValues:
    """A scenario's components by role, in plain values.

    Attributes
    ----------
    values : dict
        ``{role: {variable: value}}``.
    names : dict
        ``{role: instance name}``.
    events : list
        ``(time, role, variable, value)`` in time order (file order for equal times).
    scenario : Scenario
        What they were read from.
    """

    values: dict
    names: dict
    events: list = field(default_factory=list)
    scenario: Scenario | None = None


def scenario_of(scenario: str | os.PathLike | Scenario, *, fmu_path: str | os.PathLike | None = None,
                stop: float | None = None, step: float | None = None) -> Scenario:
    """``scenario`` itself, or the file read by :func:`armcosim.scenario.load_scenario`.

    Parameters
    ----------
    scenario : path-like or Scenario
        A scenario file or a loaded scenario.
    fmu_path : path-like, optional
        A folder searched for the FMUs (as ``--fmu-path``); only with a file.
    stop, step : float, optional
        Override the experiment's stop time and step (s); only with a file.
    """
    if isinstance(scenario, Scenario):
        if fmu_path is not None or stop is not None or step is not None:
            raise TypeError("fmu_path, stop and step apply to a scenario file; "
                            "a Scenario carries its own (armcosim.with_experiment)")
        return scenario
    return load_scenario(Path(scenario), stop=stop, step=step, fmu_path=fmu_path)


def role_values(scenario: Scenario, roles: Mapping[str, str], *, what: str) -> RoleValues:
    """Each component's role (by model name) and parameters; the events by role.

    Parameters
    ----------
    scenario : Scenario
        The loaded scenario (its components' FMUs found).
    roles : mapping
        ``{modelName: role}``.
    what : str
        The system's name, for the message when a component has no role.

    Raises
    ------
    ValueError
        A component whose model is not in ``roles``.
    """
    names, values = {}, {}
    for comp in scenario.components:
        defaults, model = start_values(comp.fmu_path)
        role = roles.get(model)
        if role is None:
            raise ValueError(f"{scenario.path}: component {comp.name} ({model}) is not part of the {what} system")
        known = set(defaults)
        for s in comp.parameters:
            for name in element_names(s.variable, known):
                defaults[name] = s.value
        names[role] = comp.name
        values[role] = defaults
    inverse = {v: k for k, v in names.items()}
    events = []
    for ev in scenario.events:                       # sorted by time, file order for equal times
        for s in ev.settings:
            role = inverse[s.component]
            for name in element_names(s.variable, values[role]):
                events.append((float(ev.time), role, name, s.value))
    return RoleValues(values, names, events, scenario)
