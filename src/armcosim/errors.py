"""One exception family for armcosim.

Every error raised on purpose by armcosim derives from :class:`ArmCosimError` and from
the builtin that best describes it, so callers can catch either.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = ["ArgumentError", "ArmCosimError", "ScenarioError", "ScenarioWarning", "StepError"]


class ArmCosimError(Exception):
    """Base class of every error raised on purpose by armcosim."""


class ArgumentError(ArmCosimError, TypeError):
    """A Python API function was given an argument of the wrong kind: the message names the
    function, the argument, what it takes and what it got (``with_parameters(scenario, values):
    values: expected a mapping {"instance.variable": value}, got a str 'plant.m_b=2'``)."""


class ScenarioError(ArmCosimError, ValueError):
    """A scenario file (or its overrides) is invalid.

    Parameters
    ----------
    path : str
        The scenario file the problems were found in.
    problems : sequence of str
        One line per problem, each naming the key path and what was expected.
    note : str, optional
        A line after the problems (what is checked once they are fixed).
    partial : Scenario, optional
        What could be read despite the problems (the components whose FMUs were found),
        so the caller can check it against the FMUs too and report everything at once.
    """

    def __init__(self, path: str, problems: Sequence[str], *, note: str | None = None, partial: Any = None):
        self.path = str(path)
        self.problems = list(problems)
        self.note = note
        self.partial = partial
        n = len(self.problems)
        head = f"{self.path}: {n} problem{'s' if n != 1 else ''} found"
        text = head + ":\n" + "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(text + (f"\n{note}" if note else ""))


class StepError(ArmCosimError, RuntimeError):
    """A component failed while the system was running.

    Parameters
    ----------
    message : str
        What happened, including the FMU's own log message when there is one.
    component : str
        Instance name of the failing component.
    time : float
        Simulation time (s) at which it failed.
    status : str
        FMI status name (``"error"``, ``"discard"``, ``"fatal"``) or ``"non-finite"``.
    variable : str or None
        The variable involved, if any.
    result : SimulationResult or None
        The partial result up to the last complete communication point (set by the
        :class:`~armcosim.master.Execution` that raises it).
    """

    def __init__(self, message: str, *, component: str, time: float, status: str,
                 variable: str | None = None, result: Any = None):
        self.component = component
        self.time = time
        self.status = status
        self.variable = variable
        self.result = result
        super().__init__(message)


class ScenarioWarning(UserWarning):
    """Allowed but suspicious wiring (a connection from an output without a unit to an input
    with one, a connected output without declared dependencies): issued by
    :func:`armcosim.master.check_scenario` with :func:`warnings.warn`; the command line
    prints it as ``armcosim COMMAND: warning: ...`` on stderr."""
