"""The ``adaptive`` algorithm: macro steps chosen by step doubling, rejected steps rolled back.

Each macro step from ``t0`` is taken twice from the same FMU states (``fmi2GetFMUstate``): once as one
step ``h`` (Jacobi's calls, then the propagation at ``t0 + h``), and, after ``fmi2SetFMUstate``, as two
steps ``h/2`` (with the propagation at the midpoint). Jacobi's coupling holds the inputs over a step, a
local error ``C h²`` per step, so the whole step is off by ``C h²`` and the two halves by ``C h²/2``: their
difference ``d = y_½ - y_h`` is the local error of the halves (kept), ``y_exact - y_½ ≈ d``. The error
norm is ``max_i |d_i| / (atol + rtol · max(|y_½,i|, |y_h,i|))`` over the exchanged Real outputs (those that
feed a connection): ``<= 1`` accepts the halves, ``> 1`` restores the states and retries a shorter step
(unless the step is already ``step_min``, which is then accepted and counted). The next step is
``h · min(2, max(0.2, 0.9 / sqrt(err)))`` (local order 2).

Steps are whole multiples of ``[experiment].step`` between ``step_min`` and ``step_max`` and never cross
an output row (``[output].output_interval``), an event or the stop time: those are landed on exactly (the
way to the next one in equal steps no longer than the controller's, not a long one and a short remainder),
and the rows are the same fixed grid whatever steps are taken. ``run.json`` ``adaptive``: accepted and
rejected steps, ``doStep`` calls, each accepted step ``[t_end, h, err]``, each rejection, and per
recorded output the sum of the accepted steps' ``d`` (a global error estimate that ignores how the
system damps or grows earlier errors).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ..errors import StepError

__all__ = ["AdaptiveStats", "StepGrid", "controlled_slots", "drive", "fmu_states", "stepper"]


class AdaptiveStats:
    """What the step control did (``run.json`` ``adaptive``)."""

    def __init__(self, *, rtol: float, atol: float, step_min: float, step_max: float, controlled: Sequence[str],
                 names: Sequence[str]):
        self.rtol, self.atol, self.step_min, self.step_max = rtol, atol, step_min, step_max
        self.controlled = list(controlled)
        self.names = list(names)
        self.accepted = 0
        self.rejected = 0
        self.at_step_min = 0
        self.do_steps = 0
        self.steps: list[list[float]] = []
        self.rejections: list[list[float]] = []
        self.estimate = np.zeros(len(names))

    def as_dict(self) -> dict:
        hs = [s[1] for s in self.steps]
        return {"rtol": self.rtol, "atol": self.atol, "step_min": self.step_min, "step_max": self.step_max,
                "controlled": self.controlled, "accepted": self.accepted, "rejected": self.rejected,
                "accepted_at_step_min_over_tolerance": self.at_step_min, "do_step_calls": self.do_steps,
                "h_min": min(hs) if hs else None, "h_max": max(hs) if hs else None,
                "error_max": max((s[2] for s in self.steps), default=None),
                "steps": {"columns": ["t_end", "h", "err"], "rows": self.steps},
                "rejections": {"columns": ["t_start", "h", "err"], "rows": self.rejections},
                "error_estimate": {n: float(e) for n, e in zip(self.names, self.estimate)}}


def fmu_states(comps) -> tuple[Callable, Callable, Callable]:
    """save() -> states, restore(states), free(states) over every component: fmpy's FMI 2.0 calls, or the
    adapter's for FMI 3.0 and model exchange (which also keep the master's solver time and restart it)."""
    def call(c, what, fn, t):
        try:
            return fn()
        except Exception as e:  # noqa: BLE001 - fmpy raises FMICallException
            raise StepError(f"{c.name}: {what} failed at t = {t:.9g} s ({e}); algorithm = \"adaptive\" needs it "
                            "to roll a step back", component=c.name, time=t, status="error") from None

    def calls(c):
        a = c.adapter
        if a is None:
            return c.fmu.getFMUstate, c.fmu.setFMUstate, c.fmu.freeFMUstate
        return a.get_state, a.set_state, a.free_state
    fns = [calls(c) for c in comps]

    def save(t):
        return [call(c, "fmi2GetFMUstate", f[0], t) for c, f in zip(comps, fns)]

    def restore(states, t):
        for c, f, s in zip(comps, fns, states):
            call(c, "fmi2SetFMUstate", lambda f=f, s=s: f[1](s), t)

    def free(states, t):
        for c, f, s in zip(comps, fns, states):
            call(c, "fmi2FreeFMUstate", lambda f=f, s=s: f[2](s), t)
    return save, restore, free


class StepGrid:
    """The macro steps of both adaptive drivers: whole multiples ``m`` of ``[experiment].step`` between
    ``step_min`` and ``step_max``, landing on every output row, event and the stop time (the way to the
    next one in equal steps no longer than ``m``), and the step-size rule for a local error of order
    ``1 / power`` in the step (``power`` 1/2 for step doubling, 1/3 for the extrapolated scheme)."""

    def __init__(self, exp, every: int, events: dict, power: float):
        self.step, self.N, self.start = exp.step, exp.n_steps, exp.start
        self.every = every
        self.m_min = round(exp.step_min / exp.step) if exp.step_min else 1
        self.m_max = round(exp.step_max / exp.step) if exp.step_max else self.N
        self.event_points = sorted(events)
        self.power = power

    def next_target(self, kk: int) -> int:
        nxt = min(self.N, (kk // self.every + 1) * self.every)
        for e in self.event_points:
            if e > kk:
                return min(nxt, e)
        return nxt

    def take(self, kk: int, m: int) -> tuple[int, float, float]:
        """``(me, t0, t1)``: the step from point ``kk`` for a wished length ``m``."""
        rest = self.next_target(kk) - kk              # to the next row, event or stop: in equal steps <= m
        me = max(1, math.ceil(rest / math.ceil(rest / m)))
        return me, self.start + kk * self.step, self.start + (kk + me) * self.step

    def after_rejection(self, me: int, err: float) -> int:
        return max(self.m_min, min(me - 1, int(me * max(0.2, 0.9 * err ** -self.power))))

    def after_acceptance(self, m: int, me: int, err: float) -> int:
        factor = 2.0 if err == 0.0 else min(2.0, max(0.2, 0.9 * err ** -self.power))
        base = m if me < m and err <= 1.0 else me    # a step shortened to land keeps its length
        return max(self.m_min, min(self.m_max, int(base * factor) if factor < 1.0 else max(base, int(me * factor))))


def stepper(comps, tk, run_ops, propagate, adv, prop, stats) -> Callable[..., None]:
    """``advance(t0, t1, parts=1)``: from t0 to t1 in ``parts`` equal steps of every component (Jacobi's
    calls, the propagation after each), counted in ``stats.do_steps``."""
    n_comps = len(comps)

    def advance(t0: float, t1: float, parts: int = 1) -> None:
        for j in range(parts):
            a = t0 + (t1 - t0) * j / parts
            b = t1 if j == parts - 1 else t0 + (t1 - t0) * (j + 1) / parts
            for c in comps:
                c.h.value = b - a
            tk.value = a
            run_ops(adv, a)
            stats.do_steps += n_comps
            propagate(prop, b)
    return advance


def controlled_slots(ex) -> list[int]:
    """The store slots of the exchanged Real outputs (those that feed a connection): the step control's."""
    sysm = ex.system
    return sorted({ex.slots[lk.source] for lk in sysm.links
                   if lk.source in ex.slots and sysm.component(lk.source[0]).variables[lk.source[1]].type == "Real"})


def drive(ex, *, comps, tk, apply_events, started, propagate, run_ops, point, prop, adv, events: dict, at_point,
          stop, read_extra) -> AdaptiveStats:
    """Step ``ex`` (an :class:`~armcosim.master.Execution` after its point 0) to the stop time.

    What it needs of the Execution besides its public ``system``, ``S`` and ``slots`` is handed in:
    ``comps`` (its components), ``tk`` (its step counter), ``apply_events(events, t)``, and
    ``started(stats)``, told the statistics before the first step (a run that fails records them)."""
    sysm = ex.system
    exp = sysm.experiment
    grid = StepGrid(exp, sysm.scenario.output.interval, events, 0.5)
    S = ex.S
    controlled = controlled_slots(ex)
    by_slot = {i: f"{c}.{v}" for (c, v), i in ex.slots.items()}
    stats = AdaptiveStats(rtol=exp.rtol, atol=exp.atol, step_min=grid.m_min * exp.step,
                          step_max=grid.m_max * exp.step, controlled=[by_slot[i] for i in controlled],
                          names=[by_slot[i] for i in range(len(S))])
    started(stats)
    idx = np.array(controlled, dtype=np.intp)
    save, restore, free = fmu_states(comps)
    advance = stepper(comps, tk, run_ops, propagate, adv, prop, stats)
    kk, m = 0, grid.m_min
    while kk < grid.N:
        if stop[0]:
            raise KeyboardInterrupt
        me, t0, t1 = grid.take(kk, m)
        S0 = S.copy()
        saved = save(t0)
        try:
            advance(t0, t1)                          # one step of h
            big = S.copy()
            restore(saved, t0)
            S[:] = S0
            propagate(prop, t0)                      # the inputs of t0 again
            advance(t0, t1, 2)                       # two of h/2
            d = S - big
            err = float(np.max(np.abs(d[idx]) / (exp.atol + exp.rtol * np.maximum(np.abs(S[idx]), np.abs(big[idx]))))) \
                if len(idx) else 0.0
            if not math.isfinite(err):
                err = math.inf
            if err > 1.0 and me > grid.m_min:
                restore(saved, t0)
                S[:] = S0
                propagate(prop, t0)
                stats.rejected += 1
                stats.rejections.append([t0, t1 - t0, err])
                m = grid.after_rejection(me, err)
                continue
        finally:
            free(saved, t0)
        stats.accepted += 1
        stats.at_step_min += err > 1.0
        stats.steps.append([t1, t1 - t0, err])
        stats.estimate += d
        m = grid.after_acceptance(m, me, err)
        kk += me
        if kk in events:
            apply_events(events[kk], t1)
            propagate(prop, t1)
        for _what, work in at_point:
            work(t1)
        point(kk, t1)
    return stats
