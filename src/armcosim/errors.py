"""One exception family for armcosim.

Every error raised on purpose by armcosim derives from :class:`ArmCosimError` and from
the builtin that best describes it, so callers can catch either.
"""
from __future__ import annotations

from collections.abc import Sequence


class ArmCosimError(Exception):
    """Base class of every error raised on purpose by armcosim."""


class ScenarioError(ArmCosimError, ValueError):
    """A scenario file (or its overrides) is invalid.

    Parameters
    ----------
    path : str
        The scenario file the problems were found in.
    problems : sequence of str
        One line per problem, each naming the key path and what was expected.
    """

    def __init__(self, path: str, problems: Sequence[str], *, note: str | None = None):
        self.path = str(path)
        self.problems = list(problems)
        self.note = note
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
    """

    def __init__(self, message: str, *, component: str, time: float, status: str,
                 variable: str | None = None):
        self.component = component
        self.time = time
        self.status = status
        self.variable = variable
        super().__init__(message)


class ScenarioWarning(UserWarning):
    """Allowed but suspicious wiring (a connection from an output without a unit to an input
    with one, a connected output without declared dependencies): issued by
    :func:`armcosim.master.check_scenario` with :func:`warnings.warn`; the command line
    prints it as ``armcosim COMMAND: warning: ...`` on stderr."""
