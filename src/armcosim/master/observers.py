"""Observers: read-only side concerns notified by an :class:`~armcosim.master.Execution`.

An observer must not change the system (that is what events are for).  It is
notified once at the start, at every communication point ``t_k`` after the
propagation (so the values are the consistent outputs of ``t_k``), and at the end.
The values passed to :meth:`Observer.stepped` are the master's store of exchanged
outputs; use :meth:`Observer.started`'s ``columns`` or :class:`ValueObserver` to
pick variables by name.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["Observer", "ProgressObserver", "ValueObserver"]


class Observer:
    """Base class with no-op hooks."""

    def started(self, system, *, columns: Sequence[str]) -> None:
        """Called before initialisation with the system and the recorded column names."""

    def stepped(self, k: int, time: float, values: np.ndarray) -> None:
        """Called at communication point ``k`` (``time = start + k*step``), read-only ``values``."""

    def finished(self, status: str) -> None:
        """Called at the end with ``"ok"``, ``"failed"`` or ``"interrupted"``."""


class ValueObserver(Observer):
    """Collect the values of chosen exchanged outputs at every communication point.

    Parameters
    ----------
    variables : sequence of str
        ``"instance.output"`` names (outputs exchanged by the master).

    Attributes
    ----------
    times : list of float
    values : list of numpy.ndarray
        One array per communication point, in the order of ``variables``.
    """

    def __init__(self, variables: Sequence[str]):
        self.variables = tuple(variables)
        self.times: list[float] = []
        self.values: list[np.ndarray] = []
        self._idx: np.ndarray | None = None
        self._execution = None

    def bind(self, slots: dict) -> None:
        idx = []
        for name in self.variables:
            comp, var = name.split(".", 1)
            if (comp, var) not in slots:
                raise KeyError(f"{name!r} is not an exchanged output; expected one of "
                               + ", ".join(f"{c}.{v}" for c, v in list(slots)[:8]) + ", ...")
            idx.append(slots[(comp, var)])
        self._idx = np.array(idx, dtype=np.intp)

    def started(self, system, *, columns: Sequence[str]) -> None:
        self.times.clear()
        self.values.clear()

    def stepped(self, k: int, time: float, values: np.ndarray) -> None:
        if self._idx is not None:
            self.times.append(time)
            self.values.append(values[self._idx])


class ProgressObserver(Observer):
    """A tqdm progress bar over communication points (updated every ``every`` points)."""

    def __init__(self, *, every: int = 256):
        self.every = every
        self._bar = None
        self._n = 0

    def started(self, system, *, columns: Sequence[str]) -> None:
        from tqdm import tqdm
        self._n = system.experiment.n_steps
        self._bar = tqdm(total=self._n, unit="step", leave=False, desc=system.scenario.path.stem)

    def stepped(self, k: int, time: float, values: np.ndarray) -> None:
        if self._bar is not None and k % self.every == 0:
            self._bar.update(k - self._bar.n)

    def finished(self, status: str) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
