"""Observers: read-only side concerns notified by an :class:`~armcosim.master.Execution`.

An observer must not change the system (that is what events are for).  The call order
(libcosim's ``observer``) is: :meth:`Observer.bind` once with the layout of the values,
:meth:`Observer.started` once before initialisation, :meth:`Observer.stepped` at the
communication points ``t_k`` (after the propagation, so the values are the consistent
outputs of ``t_k``) with ``k % interval == 0``, and :meth:`Observer.finished` at the end.
The values passed to :meth:`Observer.stepped` are a read-only view of the master's store
of exchanged outputs; use the slots given to :meth:`Observer.bind` or
:class:`ValueObserver` to pick variables by name.
"""
from __future__ import annotations

import sys
import time
from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["Observer", "ProgressObserver", "ValueObserver"]


class Observer:
    """Base class with no-op hooks; subclass it and implement the ones you need.

    Attributes
    ----------
    interval : int
        :meth:`stepped` is called at the points ``k`` with ``k % interval == 0`` (1: every
        point).  The compiled stepping loop (:mod:`armcosim.master.fastloop`) is kept only
        with observers whose interval is a multiple of ``Execution.CHUNK`` (256).
    """

    interval: int = 1

    def bind(self, slots: Mapping[tuple[str, str], int]) -> None:
        """Called once before the run with the layout of ``values``: ``(instance, output) -> index``."""

    def started(self, system, *, columns: Sequence[str]) -> None:
        """Called before initialisation with the system and the recorded column names."""

    def stepped(self, k: int, time: float, values: np.ndarray) -> None:
        """Called at communication point ``k`` (``time = start + k*step``) with the exchanged
        outputs (a read-only view of the master's store, laid out as given to :meth:`bind`)."""

    def finished(self, status: str) -> None:
        """Called at the end with ``"ok"``, ``"terminated"``, ``"failed"`` or ``"interrupted"``."""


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

    def bind(self, slots: Mapping[tuple[str, str], int]) -> None:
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
    """A tqdm progress bar on stderr over the communication points.

    Parameters
    ----------
    every : int
        Update the bar every ``every`` points (its :attr:`~Observer.interval`).
    lazy : bool
        Show the bar only once the run has taken 0.25 s and is expected to take more
        than about 2 s in all (what ``armcosim run`` does on a terminal); default: from
        the start.
    """

    def __init__(self, *, every: int = 256, lazy: bool = False):
        self.every = self.interval = every
        self.lazy = lazy
        self._bar = None
        self._n = 0
        self._desc = ""
        self._wall0 = 0.0

    @classmethod
    def for_run(cls, progress: bool | None) -> "ProgressObserver | None":
        """The bar an Execution shows for its ``progress`` option: ``True`` always, ``False``
        never, ``None`` only when stderr is a terminal (then lazily)."""
        if progress is False:
            return None
        if progress is None:
            try:
                if not sys.stderr.isatty():
                    return None
            except (AttributeError, ValueError):
                return None
        return cls(lazy=progress is None)

    def started(self, system, *, columns: Sequence[str]) -> None:
        self._n = system.experiment.n_steps
        self._desc = system.scenario.path.stem
        self._wall0 = time.perf_counter()
        self._bar = None
        if not self.lazy:
            self._open(0)

    def _open(self, k: int) -> None:
        from tqdm import tqdm
        self._bar = tqdm(total=self._n, initial=k, unit="step", file=sys.stderr, leave=False, desc=self._desc)

    def stepped(self, k: int, time_: float, values: np.ndarray) -> None:
        if k == 0:
            return
        if self._bar is None:
            elapsed = time.perf_counter() - self._wall0
            if elapsed < 0.25 or elapsed / k * self._n < 2.0:
                return
            self._open(k)
            return
        self._bar.update(k - self._bar.n)

    def finished(self, status: str) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
