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

from ._args import need_mapping, need_names, need_path, need_result, need_scenario
from .errors import ArgumentError
from .scenario import edit as _edit
from .scenario.edit import scenario_document, toml_dumps

__all__ = ["compare", "load_result", "load_scenario", "load_scenario_text", "overlay", "plot_html", "plot_sweep",
           "run_scenario", "scenario_document", "sweep", "with_connections", "with_experiment", "with_inputs",
           "with_parameters"]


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
    need_path("load_scenario", "path", path)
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
    return _compare(a, b, names)    # (checks its arguments)


def overlay(results, names=(), *, out=None, title=None, events=True, overwrite=False, notes=None, tmin=None,
            tmax=None, baseline=None):
    """One figure per variable or group of variables with every result drawn on it
    (:func:`armcosim.overlay.plot_variables`).

    Parameters
    ----------
    results : iterable
        ``SimulationResult`` objects or run folders; the legend shows each run's label with
        its overrides (each run its own line style), partial runs marked.
    names : sequence, optional
        One figure per entry: a name (``"plant.phi"``, ``"controller.p_hat[1:2]"``) or a list of
        names drawn together (``["plant.tip_y", "trajectory.y_d"]``); default: the runs' main outputs.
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
    tmin, tmax : float, optional
        Time window (s).
    baseline : SimulationResult or path-like, optional
        Draw each result minus this one (same time grid).

    Returns
    -------
    list
        The matplotlib figures, or with ``out`` the PNG paths written.
    """
    from .overlay import plot_variables
    from .results import SimulationResult
    if isinstance(results, (SimulationResult, str, os.PathLike)):
        raise ArgumentError(
            f"overlay: results: expected a list of results or run folders, got one ({type(results).__name__}); "
            f"write [result]")
    try:
        results = list(results)
    except TypeError:
        need_result("overlay", "results", results, of=SimulationResult)
    for r in results:
        need_result("overlay", "results", r, of=SimulationResult, folder_too=True)
    need_names("overlay", "names", names)
    return plot_variables(results, list(names), out=out, title=title, events=events, overwrite=overwrite,
                          notes=notes, tmin=tmin, tmax=tmax, baseline=baseline)


def plot_sweep(sweep_dir, *, out=None, metrics=None, overwrite=False, notes=None):
    """PNGs of a sweep folder: each metric against each axis, heat maps over pairs of axes, failed runs marked
    (:func:`armcosim.sweep.plot.plot_sweep`, ``armcosim plot SWEEP_DIR``).

    Parameters
    ----------
    sweep_dir : path-like
        The ``out`` folder of :func:`sweep` (``sweep.csv``, ``sweep.json``).
    out : path-like, optional
        Where to write (default ``sweep_dir/plots``).
    metrics : sequence of str, optional
        Only these metric columns.
    overwrite : bool
        Replace PNGs already there.
    notes : list of str, optional
        Receives a line per failed run.

    Returns
    -------
    list of pathlib.Path
    """
    from .sweep.plot import plot_sweep as _plot
    return _plot(sweep_dir, out=out, metrics=metrics, overwrite=overwrite, notes=notes)


def plot_html(results, path, *, show=(), tmin=None, tmax=None, overwrite=False, notes=None):
    """One self-contained interactive HTML file of runs overlaid (:func:`armcosim.interactive.write_html`,
    ``armcosim plot --html``; needs the ``html`` extra).

    Parameters
    ----------
    results : iterable
        ``SimulationResult`` objects or run folders.
    path : path-like
        The ``.html`` file to write.
    show : sequence, optional
        The signals drawn when the page opens (as ``names`` of :func:`overlay`); every recorded
        signal can be picked in the page.
    tmin, tmax : float, optional
        Time window (s).
    overwrite : bool
        Replace the file if it exists.
    notes : list of str, optional
        Receives notes.

    Returns
    -------
    pathlib.Path
    """
    from .interactive import write_html
    return write_html(list(results), path, show=show, tmin=tmin, tmax=tmax, overwrite=overwrite, notes=notes)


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


def with_inputs(scenario, inputs: Mapping[str, Any], *, interpolation: str = "linear", check: bool = True):
    """A copy of ``scenario`` whose components' inputs are driven by signal tables.

    Parameters
    ----------
    scenario : Scenario
    inputs : mapping
        ``{component: CSV path, numpy structured array (time first) or {name: array}}``;
        see :func:`armcosim.scenario.edit.with_inputs`.
    interpolation : {"linear", "hold"}
        Real inputs between rows (Integer, Boolean, Enumeration always hold).
    check : bool
        Read the tables and check them against the FMUs now (default True).

    Returns
    -------
    Scenario
    """
    need_scenario("with_inputs", scenario)
    need_mapping("with_inputs", "inputs", inputs, example='{"plant.tau[1]": "table.csv"}', optional=False)
    return _checked(_edit.with_inputs(scenario, inputs, interpolation=interpolation), check)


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
    need_scenario("with_parameters", scenario)
    need_mapping("with_parameters", "values", values, example='{"plant.m_b": 3.0}', optional=False)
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
    need_scenario("with_experiment", scenario)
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
    need_scenario("with_connections", scenario)
    return _checked(_edit.with_connections(scenario, add=add, remove=remove), check)
