"""The Python API in one place (documented in ``docs/api.md``).

Load, change and run scenarios; read, compare and plot results; sweep.  A changed
scenario goes through the same checks as a scenario file: :func:`with_parameters`,
:func:`with_experiment` and :func:`with_connections` return a new frozen
:class:`~armcosim.scenario.Scenario` or raise :class:`~armcosim.errors.ScenarioError`
with the problems, exactly as ``load_scenario`` (file-level checks, the functions of
:mod:`armcosim.scenario.edit`) and, unless ``check=False``, ``check_scenario``
(against the FMUs' modelDescriptions) would.

Parameter and experiment changes are recorded as overrides (``run.json`` and plot
legends show them, and a rerun applies them); connection changes rewrite the
scenario document (``run.json`` then holds the changed text).
"""
from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from .scenario import edit as _edit
from .scenario.edit import scenario_document, toml_dumps

__all__ = ["compare", "load_result", "load_scenario", "load_scenario_text", "overlay", "run_scenario",
           "scenario_document", "sweep", "with_connections", "with_experiment", "with_parameters"]


def load_scenario(path, *, check: bool = True, **kw):
    """Read a scenario file and check it as ``armcosim validate`` does.

    Parameters
    ----------
    path : path-like
        A ``.toml`` or ``.ssp`` file.
    check : bool
        Also check it against the FMUs' modelDescriptions (variable names, causality, type,
        min/max: :func:`armcosim.master.check_scenario`); default True.  The file-level checks
        (keys, types, time grid, connections, FMU files found) are always made.
    **kw
        ``stop``, ``step``, ``algorithm``, ``set``, ``fmu_path``, as for
        :func:`armcosim.scenario.load_scenario`.

    Returns
    -------
    Scenario
        Frozen; change it with :func:`with_parameters`, :func:`with_experiment`,
        :func:`with_connections`.

    Raises
    ------
    ScenarioError
        Every problem found, the file's and (with ``check``) the FMUs' at once.
    """
    from .scenario import load_scenario as _load
    return _checked(_load(path, **kw), check)


def run_scenario(scenario, **kw):
    """:func:`armcosim.master.run_scenario` (see there)."""
    from .master import run_scenario as _run
    return _run(scenario, **kw)


def load_result(directory):
    """:func:`armcosim.results.load`: a run folder as a :class:`~armcosim.results.SimulationResult`."""
    from .results import load
    return load(directory)


def sweep(scenario, vary=None, **kw):
    """:func:`armcosim.sweep.sweep`: returns a :class:`~armcosim.sweep.SweepResult` (``.rows``,
    ``.to_pandas()``); ``vary=None``: the scenario's ``[sweep]`` table; ``metrics={name: f}``."""
    from .sweep import sweep as _sweep
    return _sweep(scenario, vary, **kw)


def compare(a, b, names=None):
    """Per column, the largest difference of two runs (:func:`armcosim.results.compare`).

    Parameters
    ----------
    a, b : SimulationResult
        Two runs on the same time grid.
    names : sequence of str, optional
        Only these columns (vector base names expand).

    Returns
    -------
    dict
        ``{column: {"max_abs": float, "t": float, "rms": float}}``.
    """
    from .results import compare as _compare
    return _compare(a, b, names)


def overlay(results, names=(), *, out=None, title=None, events=True, overwrite=False, notes=None):
    """One figure per variable with every result drawn on it (:func:`armcosim.overlay.plot_variables`).

    Parameters
    ----------
    results : iterable
        ``SimulationResult`` objects or run folders; the legend shows each run's label with
        its overrides, partial runs marked.
    names : sequence of str, optional
        Variables (vector base names expand); default: the runs' main outputs.
    out : path-like, optional
        A folder to save the PNGs in (PNGs already there are kept unless ``overwrite``).
    title : str, optional
        Figure title.
    events : bool
        Mark the event times.
    overwrite : bool
        Replace PNGs already in ``out``.
    notes : list of str, optional
        Receives a line for each run left off a figure.

    Returns
    -------
    list
        The matplotlib figures, or with ``out`` the PNG paths written.
    """
    from .overlay import plot_variables
    return plot_variables(list(results), list(names), out=out, title=title, events=events, overwrite=overwrite,
                          notes=notes)


# --------------------------------------------------------------------------- changed scenarios


def _checked(sc, check: bool):
    if check:
        from .master import check_scenario
        check_scenario(sc)
    return sc


def load_scenario_text(text: str | None = None, *, path: str | os.PathLike, document: dict | None = None,
                       fmus: Mapping[str, str] | None = None, stop: float | None = None, step: float | None = None,
                       algorithm: str | None = None, set: Mapping[str, Any] | None = None, fmu_path=None,
                       origin: str | None = None, check: bool = True):
    """A scenario from TOML ``text`` (or a ``document``), checked as a file at ``path`` would be.

    Parameters
    ----------
    text, path, document, fmus, stop, step, algorithm, set, fmu_path, origin
        As :func:`armcosim.scenario.edit.load_scenario_text` takes them (``path``: FMUs are
        looked up from its folder; ``fmus``: ``{component: file}`` replaces the FMU files
        named in the text).
    check : bool
        Also check against the FMUs (:func:`armcosim.master.check_scenario`); default True, as
        :func:`load_scenario` and the ``with_*`` functions.

    Returns
    -------
    Scenario
    """
    sc = _edit.load_scenario_text(text, path=path, document=document, fmus=fmus, stop=stop, step=step,
                                  algorithm=algorithm, set=set, fmu_path=fmu_path, origin=origin)
    return _checked(sc, check)


def with_parameters(scenario, values: Mapping[str, Any], *, check: bool = True):
    """A copy of ``scenario`` with parameter values changed, recorded as overrides (``set``).

    Parameters
    ----------
    scenario : Scenario
    values : mapping
        ``{"plant.m_b": 3.0, "controller.kp": [200.0, 200.0]}`` (a vector's base name sets
        every element).  Later changes win over earlier ones and over the file.
    check : bool
        Also check against the FMUs (names, causality, type, min/max); default True.

    Returns
    -------
    Scenario
    """
    return _checked(_edit.with_parameters(scenario, values), check)


def with_experiment(scenario, *, check: bool = True, start: float | None = None, stop: float | None = None,
                    step: float | None = None, algorithm: str | None = None, order: Sequence[str] | None = None,
                    output_interval: float | None = None):
    """A copy with the experiment changed.

    Parameters
    ----------
    scenario : Scenario
    check : bool
        Also check against the FMUs; default True.
    start, stop, step, algorithm, order, output_interval
        As :func:`armcosim.scenario.edit.with_experiment` takes them (``stop``, ``step``,
        ``algorithm`` recorded as overrides; ``start``, ``order``, ``output_interval``
        written into the document).

    Returns
    -------
    Scenario
    """
    return _checked(_edit.with_experiment(scenario, start=start, stop=stop, step=step, algorithm=algorithm,
                                          order=order, output_interval=output_interval), check)


def with_connections(scenario, *, add: Iterable[Any] = (), remove: Iterable[Any] = (), check: bool = True):
    """A copy with connections removed, then added.

    Parameters
    ----------
    scenario : Scenario
    add, remove : iterable, optional
        Each ``"a.y -> b.u"``, a pair ``("a.y", "b.u")`` or ``{"from": ..., "to": ...}``.
        Removing a connection the scenario does not have is an error listing the ones it has.
    check : bool
        Also check against the FMUs; default True.

    Returns
    -------
    Scenario
    """
    return _checked(_edit.with_connections(scenario, add=add, remove=remove), check)
