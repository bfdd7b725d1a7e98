"""The co-simulation master: Scenario → :func:`resolve` → System → :class:`Execution` → SimulationResult.

>>> from armcosim.master import run_scenario           # doctest: +SKIP
>>> result = run_scenario("scenarios/fotouhi_case1.toml", stop=1.0)
>>> result["controller.p_hat[1]"][-1]
"""
from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import ScenarioError, StepError
from ..scenario import Scenario, load_scenario
from .algorithms import Algorithm, GaussSeidel, Jacobi, Op, Plan, get_algorithm
from .execution import Execution
from .limits import check_limits
from .observers import Observer, ProgressObserver, ValueObserver
from .system import ComponentInfo, Link, System, VariableInfo, read_component_info, resolve

__all__ = ["Algorithm", "ComponentInfo", "Execution", "GaussSeidel", "Jacobi", "Link", "Observer", "Op", "Plan",
           "ProgressObserver", "System", "ValueObserver", "VariableInfo", "check_scenario", "get_algorithm",
           "read_component_info", "resolve", "run_scenario"]

log = logging.getLogger("armcosim.master")


def check_scenario(scenario: str | os.PathLike | Scenario, *, stop: float | None = None,
                   step: float | None = None, algorithm: str | None = None, set: Mapping[str, Any] | None = None,
                   fmu_path: Sequence[str | os.PathLike] | None = None, strict: bool = False,
                   _call: str | None = None) -> System:
    """Load (if given a path), apply overrides and resolve: every check, no FMU instantiated.

    Parameters are those of :func:`run_scenario`.  Every warning (``System.warnings``, among
    them one per unfed input, ``System.unfed``) is issued as a
    :class:`~armcosim.errors.ScenarioWarning`; with ``strict=True`` unfed inputs are errors.  On a :class:`Scenario` object the
    overrides are applied as :func:`armcosim.api.with_experiment` and
    :func:`armcosim.api.with_parameters` apply them (recorded as overrides, checked alike);
    ``fmu_path`` needs a path (a Scenario's FMUs are already found).

    Raises
    ------
    ScenarioError
    """
    from .._args import need_mapping, need_path

    call = _call or "check_scenario"
    need_path(call, "scenario", scenario, scenario_too=True)
    need_mapping(call, "set", set, example='{"plant.m_b": 3.0}')
    if isinstance(scenario, Scenario):
        if fmu_path is not None:
            raise TypeError("fmu_path needs a scenario path: a Scenario object's FMUs were found when it was "
                            "loaded; pass fmu_path to load_scenario")
        from ..scenario import edit
        sc = scenario
        if any(x is not None for x in (stop, step, algorithm)):
            sc = edit.with_experiment(sc, stop=stop, step=step, algorithm=algorithm)
        if set:
            sc = edit.with_parameters(sc, set)
    else:
        try:
            sc = load_scenario(scenario, stop=stop, step=step, algorithm=algorithm, set=set, fmu_path=fmu_path)
        except ScenarioError as err:
            partial = err.partial
            if partial is None:
                raise
            # the file has problems of its own; check what can be checked against the FMUs
            # that were found too, and report everything at once
            try:
                resolve(partial)
            except ScenarioError as more:
                problems = err.problems + [p for p in more.problems if p not in err.problems]
                raise ScenarioError(err.path, problems) from None
            raise ScenarioError(err.path, err.problems) from None
    try:
        system = resolve(sc)
    except ScenarioError as err:
        if isinstance(scenario, Scenario) or err.path != str(sc.path):
            raise
        # headed by the path as the user gave it, as the file-level problems are
        raise ScenarioError(str(scenario), err.problems, note=err.note, partial=err.partial) from None
    check_limits(system)
    from .. import papers
    extra = papers.warnings(system)        # a paper's word on a system it recognises
    if extra:
        from dataclasses import replace
        system = replace(system, warnings=system.warnings + tuple(extra))
    if strict and system.unfed:
        fname = system.scenario.path.name
        raise ScenarioError(str(scenario) if not isinstance(scenario, Scenario) else str(sc.path),
                            [u.text(fname) for u in system.unfed],
                            note="strict: an input that no connection feeds and the scenario sets no value for "
                                 "is an error")
    if system.warnings:
        import warnings

        from ..errors import ScenarioWarning
        for w in system.warnings:
            warnings.warn(w, ScenarioWarning, stacklevel=2)
    return system


def run_scenario(scenario: str | os.PathLike | Scenario, *, stop: float | None = None, step: float | None = None,
                 algorithm: str | None = None, set: Mapping[str, Any] | None = None,
                 fmu_path: Sequence[str | os.PathLike] | None = None, out: str | os.PathLike | None = None,
                 overwrite: bool = False, observers: Sequence[Observer] = (), progress: bool | None = None,
                 strict: bool = False):
    """Run a scenario file and return its :class:`~armcosim.results.SimulationResult`.

    Parameters
    ----------
    scenario : path-like or Scenario
        The TOML scenario (or an already loaded :class:`Scenario`, without overrides).
    stop, step : float, optional
        Override the experiment's stop time and base step (s).
    algorithm : {"jacobi", "gauss-seidel", "jacobi-sampled"}, optional
        Override the algorithm.
    set : mapping, optional
        Parameter overrides ``{"plant.m_b": 3.0, "controller.kp": [225, 225]}``.
    fmu_path : sequence of path-like, optional
        Extra folders to search for FMUs.
    out : path-like, optional
        Stream the run into this folder: ``run.json`` (status ``running``) at the start,
        rows appended to ``results.csv`` while stepping, ``run.json`` replaced at the end
        (also for a failed or interrupted run).  Checked, created and locked before
        anything runs (:func:`armcosim.outputs.prepare_output_dir`).
    overwrite : bool
        Replace a run the folder already holds (default: refuse, the old run is kept).
    observers : sequence of Observer, optional
    progress : bool or None, optional
        Progress bar: ``None`` = only on a terminal for runs longer than about 2 s.
    strict : bool
        Unfed inputs (no connection feeds them, the scenario sets no value for them) are
        errors (default: one :class:`~armcosim.errors.ScenarioWarning` each, and listed in
        ``run.json`` as ``unfed_inputs``).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ScenarioError
        Invalid scenario or overrides (nothing was run).
    OutputError
        ``out`` cannot be used (nothing was run), or writing failed during the run
        (``err.during_run``; the rows written so far are kept).
    StepError
        The run failed; ``err.result`` holds the partial result (saved to ``out``
        when given).
    Interrupted
        SIGINT, SIGTERM, SIGHUP or SIGQUIT (a ``KeyboardInterrupt``): the run stopped at the
        next communication point; ``err.result`` holds what was recorded (saved to ``out``).
    """
    from ..outputs import OutputError, check_free_space, prepare_output_dir
    from ..results import RUN_FILES, ResultsWriter, describe_run_folder
    from ..signals import Interrupted, StopFlag, deferred_signals, signal_name

    from .._args import need_path

    if out is not None:
        need_path("run_scenario", "out", out)
    if not isinstance(observers, (list, tuple)) or not all(isinstance(o, Observer) for o in observers):
        from ..errors import ArgumentError
        raise ArgumentError(f"run_scenario: observers: expected a list of armcosim.master.Observer, got "
                            f"{type(observers).__name__} {observers!r:.60}")
    system = check_scenario(scenario, stop=stop, step=step, algorithm=algorithm, set=set, fmu_path=fmu_path,
                            strict=strict, _call="run_scenario")
    lock = writer = None
    if out is not None:
        lock = prepare_output_dir(out, existing=RUN_FILES, overwrite=overwrite, what="run folder",
                                  describe=describe_run_folder)
        exp = system.experiment
        rows = exp.n_steps // system.scenario.output.interval + 2
        try:
            check_free_space(out, rows * (1 + len(system.columns)) * 12, what="results.csv")
        except BaseException:
            lock.release()
            raise
        writer = ResultsWriter(out)
    flag = StopFlag()
    try:
        with deferred_signals(flag):
            ex = Execution(system, observers=observers, progress=progress, sink=writer, stop=flag)
            try:
                with ex:
                    result = ex.run()
            except (StepError, OutputError) as e:
                _finish(writer, e.result, e)
                raise
            except KeyboardInterrupt as e:
                res = ex.result
                _finish(writer, res, None)
                err = Interrupted(flag[0] or getattr(e, "signum", 0),
                                  res.error if res is not None else str(e))
                err.result = res
                raise err from None
            _finish(writer, result, None)
        if flag[0]:
            # the signal came after the last step, while the run was written: delivered now
            err = Interrupted(flag[0], f"interrupted by {signal_name(flag[0])} after the run finished: its results "
                                       f"are complete (status {result.status})")
            err.result = result
            raise err
        return result
    except BaseException as e:
        if writer is None or writer.done:
            raise
        # ended before its final run.json (a second Ctrl-C while it was written, an error outside the
        # stepping loop): run.json must not go on saying 'running'
        stopped = isinstance(e, (KeyboardInterrupt, SystemExit))
        said = (str(e) or f"interrupted by {signal_name(getattr(e, 'signum', 2))}" if isinstance(e, KeyboardInterrupt)
                else "interrupted by a signal" if stopped else f"{type(e).__name__}: {e}")
        kept = f"the {writer.rows_written} rows written to {writer.directory}/ before are kept"
        writer.abandon("interrupted" if stopped else "failed", f"{said}; {kept}")
        if isinstance(e, KeyboardInterrupt):
            err = Interrupted(getattr(e, "signum", 0) or flag[0], f"{said}; {kept}")
            err.result = None
            raise err from None
        raise
    finally:
        if writer is not None:
            writer.close()
        if lock is not None:
            lock.release()


def _finish(writer, result, error) -> None:
    """Write what was recorded and the final run.json; a write error during a failed run is noted in it."""
    from ..outputs import OutputError

    if writer is None or result is None or writer.fd is None:
        return
    try:
        writer.finish(result)
    except OutputError as e:
        if error is None:
            raise
        if str(e) not in str(error):      # the same write error again is said once, by the caller
            log.error("%s (while saving the partial results of a failed run)", e)
