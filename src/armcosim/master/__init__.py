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
from .observers import Observer, ProgressObserver, ValueObserver
from .system import ComponentInfo, Link, System, VariableInfo, read_component_info, resolve

__all__ = ["Algorithm", "ComponentInfo", "Execution", "GaussSeidel", "Jacobi", "Link", "Observer", "Op", "Plan",
           "ProgressObserver", "System", "ValueObserver", "VariableInfo", "check_scenario", "get_algorithm",
           "read_component_info", "resolve", "run_scenario"]

log = logging.getLogger("armcosim.master")


def check_scenario(scenario: str | os.PathLike | Scenario, *, stop: float | None = None,
                   step: float | None = None, algorithm: str | None = None, set: Mapping[str, Any] | None = None,
                   fmu_path: Sequence[str | os.PathLike] | None = None) -> System:
    """Load (if given a path), apply overrides and resolve: every check, no FMU instantiated.

    Parameters are those of :func:`run_scenario`.  A :class:`Scenario` object is
    accepted only without overrides (overrides are applied while loading the file).

    Raises
    ------
    ScenarioError
    """
    if isinstance(scenario, Scenario):
        if any(x is not None for x in (stop, step, algorithm, set, fmu_path)):
            raise TypeError("overrides (stop, step, algorithm, set, fmu_path) need a scenario path, not a "
                            "Scenario object; pass the path")
        sc = scenario
    else:
        try:
            sc = load_scenario(scenario, stop=stop, step=step, algorithm=algorithm, set=set, fmu_path=fmu_path)
        except ScenarioError as err:
            partial = getattr(err, "partial", None)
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
    return resolve(sc)


def run_scenario(scenario: str | os.PathLike | Scenario, *, stop: float | None = None, step: float | None = None,
                 algorithm: str | None = None, set: Mapping[str, Any] | None = None,
                 fmu_path: Sequence[str | os.PathLike] | None = None, out: str | os.PathLike | None = None,
                 observers: Sequence[Observer] = (), progress: bool | None = None):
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
        If given, write ``results.csv`` and ``run.json`` there (also for a partial run).
    observers : sequence of Observer, optional
    progress : bool or None, optional
        Progress bar: ``None`` = only on a terminal for runs longer than about 2 s.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ScenarioError
        Invalid scenario or overrides (nothing was run).
    StepError
        The run failed; ``err.result`` holds the partial result (saved to ``out``
        when given).
    """
    system = check_scenario(scenario, stop=stop, step=step, algorithm=algorithm, set=set, fmu_path=fmu_path)
    ex = Execution(system, observers=observers, progress=progress)
    try:
        with ex:
            result = ex.run()
    except StepError as e:
        res = getattr(e, "result", None)
        if out is not None and res is not None:
            res.save(out)
        raise
    except KeyboardInterrupt:
        if out is not None and ex.result is not None:
            ex.result.save(out)
        raise
    if out is not None:
        result.save(out)
    return result
