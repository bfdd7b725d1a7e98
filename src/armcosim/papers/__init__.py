"""Paper-specific code (references, metrics, figures, analysis), kept out of the generic core.

Each paper is a subpackage offering one :class:`Paper` as its ``PAPER`` attribute: the
protocol through which the generic core (plotting, sweeps, the command line) uses it
without naming it.  The papers are listed in :data:`PAPERS`; a new paper is a new
subpackage and one line there.

- :mod:`armcosim.papers.fotouhi1999`: adaptive computed-torque control of a two-link arm.
- :mod:`armcosim.papers.ge2000`: two cooperating manipulators, model-based and RBF control.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..figures import FigureSet

__all__ = ["PAPERS", "Paper", "commands", "figure_sets", "metric_unit", "papers", "sweep_metrics"]

#: The paper subpackages, in the order their offers are tried.
PAPERS: tuple[str, ...] = ("armcosim.papers.fotouhi1999", "armcosim.papers.ge2000")


@dataclass(frozen=True)
class Paper:
    """What one paper offers the generic core.

    Attributes
    ----------
    name : str
        Short name, e.g. ``"fotouhi1999"``.
    title : str
        The reference, one line.
    figures : tuple of FigureSet
        Figure sets for ``armcosim plot`` (each with its own detector).
    recognizes : callable or None
        ``recognizes(system) -> bool``: this paper's metrics apply to the resolved system.
    sweep_metrics : callable or None
        ``sweep_metrics(result, system) -> dict``: metric columns of one run of a
        recognised system (``armcosim sweep``).
    commands : tuple of (str, str)
        Extra ``armcosim`` subcommands: ``(name, module)``, the module having
        ``add_parser(subparsers)`` and ``run(args)``.
    sweep_metrics_help : str
        What the metric columns of ``sweep_metrics`` mean (``armcosim sweep --help``).
    metric_unit : callable or None
        ``metric_unit(column) -> str or None``: the unit of one of its metric columns where it
        is not the unit of the variable the column names (``settle5:c.p_hat[1]`` is in s);
        ``None`` for a column it does not know (``armcosim plot SWEEP_DIR``).
    warnings : callable or None
        ``warnings(system) -> list of str``: what is allowed but makes one of its outputs
        meaningless for a recognised system (issued by ``check_scenario`` with the master's own).
    """

    name: str
    title: str
    figures: tuple[FigureSet, ...] = ()
    recognizes: Callable[[Any], bool] | None = None
    sweep_metrics: Callable[[Any, Any], dict] | None = None
    commands: tuple[tuple[str, str], ...] = ()
    sweep_metrics_help: str = ""
    metric_unit: Callable[[str], str | None] | None = None
    warnings: Callable[[Any], list] | None = None


def papers() -> tuple[Paper, ...]:
    """Every paper's :class:`Paper`, in the order of :data:`PAPERS`."""
    return tuple(importlib.import_module(module).PAPER for module in PAPERS)


def figure_sets() -> list[FigureSet]:
    """All papers' figure sets."""
    return [fs for paper in papers() for fs in paper.figures]


def sweep_metrics(result, system) -> dict | None:
    """The sweep metrics of the first paper that recognises ``system``; ``None`` if none does.

    Parameters
    ----------
    result : SimulationResult
        The run (at least one row).
    system : System
        Its resolved system.
    """
    for paper in papers():
        if paper.sweep_metrics is not None and paper.recognizes is not None and paper.recognizes(system):
            return paper.sweep_metrics(result, system)
    return None


def warnings(system) -> list[str]:
    """The warnings of the papers that recognise ``system`` (their ``warnings`` hooks)."""
    return [w for paper in papers() if paper.warnings is not None and paper.recognizes is not None
            and paper.recognizes(system) for w in paper.warnings(system)]


def metric_unit(column: str) -> str | None:
    """The unit of a sweep metric column as the first paper that knows it says; ``None`` if none does.

    Parameters
    ----------
    column : str
        A column of ``sweep.csv`` (``settle5:controller.p_hat[1]``, ``max_tip_error_m``).
    """
    for paper in papers():
        if paper.metric_unit is not None:
            unit = paper.metric_unit(column)
            if unit is not None:
                return unit
    return None


def commands() -> list[tuple[str, str]]:
    """All papers' extra subcommands ``(name, module)``."""
    return [cmd for paper in papers() for cmd in paper.commands]
