"""Limits checked before a run: the time grid and the recording must fit.

Called by :func:`armcosim.master.check_scenario` (so ``validate``, ``run`` and ``sweep``
refuse the same scenarios), with the numbers in the message: a step of ``1e-12`` s over
37 s validated, then died in ``numpy.zeros`` with ``MemoryError: 37.1 TiB``.
"""
from __future__ import annotations

import math
import os

from ..errors import ScenarioError

__all__ = ["available_memory", "check_limits", "recording_bytes", "MAX_SOLVER_STEPS", "MEMORY_FRACTION"]

#: A recording may use at most this fraction of the memory available when the run starts.
MEMORY_FRACTION = 0.5
#: Bytes per recorded value while a run ends: the float recording plus the result's copy.
_BYTES_PER_VALUE = 16
#: Largest step count for which ``start + k*step`` is exact in ``k`` (float64 integers).
MAX_STEPS = 2 ** 53
#: Most solver steps a model-exchange ``max_step`` may imply over the run: beyond it the run cannot
#: finish in any useful time (a solver step costs microseconds to milliseconds: 1e9 steps are hours).
MAX_SOLVER_STEPS = 1e9


def available_memory() -> int | None:
    """Bytes of memory available now (``MemAvailable`` of /proc/meminfo), or None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def recording_bytes(n_steps: int, interval: int, n_columns: int) -> tuple[int, int]:
    """``(rows, bytes)`` of a run's recording (upper bound)."""
    rows = n_steps // max(interval, 1) + 2
    return rows, rows * n_columns * _BYTES_PER_VALUE


def check_limits(system, *, memory: int | None = None) -> None:
    """Raise :class:`ScenarioError` when the time grid or the recording cannot work.

    Parameters
    ----------
    system : System
    memory : int, optional
        Bytes available (default: :func:`available_memory`).
    """
    from ..outputs import human_size

    sc = system.scenario
    exp = system.experiment
    problems = []
    n, h = exp.n_steps, exp.step
    if n > MAX_STEPS:
        problems.append(f"[experiment]: {n:.3g} steps of {h:g} s: at most 2**53 = {MAX_STEPS:.3g} steps keep "
                        f"t_k = start + k*step exact; use a larger step")
    span = max(abs(exp.start), abs(exp.stop))
    if span > 0 and h < 8 * math.ulp(span):
        problems.append(f"[experiment].step: {h:g} s is below the resolution of float64 time near t = {span:g} s "
                        f"({math.ulp(span):.3g} s): each t_k = start + k*step would be rounded by more than 1/8 of a step")
    problems += _solver_limits(system)
    # columns: time, the exchanged outputs (each link's source) and the recorded variables
    exchanged = {lk.source for lk in system.links}
    n_cols = 1 + len(exchanged | set(system.columns))
    rows, need = recording_bytes(n, sc.output.interval, n_cols)
    avail = available_memory() if memory is None else memory
    if avail is not None and need > MEMORY_FRACTION * avail:
        problems.append(
            f"[experiment]: {n:.4g} steps of {h:g} s record {rows:.4g} rows x {n_cols} columns = about "
            f"{human_size(need)} in memory, more than {MEMORY_FRACTION:.0%} of the {human_size(avail)} available; "
            f"use a larger step, a shorter stop, or record less often ([output] output_interval, now "
            f"{sc.output.interval * h:g} s = every {sc.output.interval} steps)")
    if problems:
        raise ScenarioError(str(sc.path), problems)


def _solver_limits(system) -> list[str]:
    """A model-exchange ``max_step`` that implies more than :data:`MAX_SOLVER_STEPS` steps."""
    exp = system.experiment
    span = exp.stop - exp.start
    out = []
    for info in system.components:
        max_step = (info.solver or {}).get("max_step") if info.interface == "me" else None
        if max_step is None or span <= 0:
            continue
        n = span / max_step
        if n > MAX_SOLVER_STEPS:
            out.append(f"[components.{info.name}.solver].max_step: {max_step:g} s over the {span:g} s of the run means "
                       f"at least {n:.3g} solver steps, more than {MAX_SOLVER_STEPS:.0e}: the run would not finish; "
                       f"use a max_step of at least {span / MAX_SOLVER_STEPS:.3g} s, or none (the solver chooses)")
    return out
