"""``algorithm = "adaptive"`` with ``extrapolation = "richardson"``: three coupled runs at once, extrapolated.

Jacobi's coupling holds every input over a communication step: its global error is first order in the
step, ``y_h(t) = y(t) + c1(t) h + c2(t) h² + ...`` (case 1: ratios 2.0-2.1 when h halves). The run carries
three *tracks*, each a complete co-simulation of the same system with its own FMU states
(``fmi2GetFMUstate``), over the same macro steps ``H``: track 0 takes each macro step as one step ``H``,
track 1 as two of ``H/2``, track 2 as four of ``H/4``. On the output grid (every row is the end of a macro
step) the tracks give ``y_H``, ``y_½`` and ``y_¼``; global Richardson extrapolation removes ``c1``:

    R1 = 2 y_½ - y_H,   R2 = 2 y_¼ - y_½,   y - R2 ≈ (R2 - R1) / 3 = (2 y_¼ - 3 y_½ + y_H) / 3.

The rows are ``R2`` for the continuous Real variables (Integer, Boolean and discrete values are track 2's)
and ``run.json`` ``adaptive.error_estimate`` is ``(R2 - R1) / 3`` at the last row, per recorded column (an
estimate of the reported value's error, ``exact - reported``); ``error_estimate_max`` the largest magnitude
over the rows. The extrapolation is global (the tracks are never corrected, only combined), so it is sound
where the expansion holds: a smooth system and steps that are the same fraction of ``H`` in every track. A
discrete change that lands at different times in different tracks (a parameter reset triggered inside a
step, a zero crossing in an FMU) breaks it: the estimate then jumps, which ``error_estimate_max`` shows.

The macro step ``H`` is chosen by the local error of the extrapolated scheme: from track 2's state at
``t0`` the step is also taken as one step ``H`` and as two of ``H/2`` (then rolled back), which with track
2's four quarter steps gives the *local* ``R1``, ``R2`` from one state; ``d = (R2 - R1) / 3`` on the
exchanged Real outputs, ``err = max |d| / (atol + rtol |y|)``. ``err <= 1`` keeps the step (tracks 0 and 1
then take it too), ``> 1`` rolls track 2 back and retries a shorter step (at ``step_min`` it is kept and
counted). The local error of ``R2`` is ~ H³, so the next step is ``H · min(2, max(0.2, 0.9 err^(-1/3)))``.
Cost: ten ``doStep`` calls per component and macro step (1 + 2 + 4 for the tracks, 1 + 2 for the test),
three ``fmi2GetFMUstate``, five ``fmi2SetFMUstate``.

Steps, rows, events and the stop time are landed on as in :mod:`armcosim.master.adaptive` (whole multiples
of ``step``, the output grid fixed); events are applied in every track.
"""
from __future__ import annotations

import math

import numpy as np

from .adaptive import AdaptiveStats, StepGrid, controlled_slots, fmu_states, stepper

__all__ = ["RichardsonStats", "drive"]

#: Sub-steps per macro step of the three tracks.
PARTS = (1, 2, 4)


class RichardsonStats(AdaptiveStats):
    """What the step control and the extrapolation did (``run.json`` ``adaptive``)."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.estimate_max = np.zeros(len(self.names))

    def as_dict(self) -> dict:
        d = super().as_dict()
        d["extrapolation"] = "richardson"
        d["tracks"] = {"sub_steps": list(PARTS), "reported": "2 y(H/4) - y(H/2)",
                       "error_estimate": "(2 y(H/4) - 3 y(H/2) + y(H)) / 3 at the last row (exact - reported)"}
        d["error_estimate_max"] = {n: float(e) for n, e in zip(self.names, self.estimate_max)}
        return d


def _continuous(sysm, cvs) -> np.ndarray:
    """Mask of the (component, variable) pairs that are continuous Reals (extrapolated)."""
    out = []
    for c, v in cvs:
        var = sysm.component(c).variables[v]
        out.append(var.type == "Real" and var.variability == "continuous")
    return np.array(out, dtype=bool)


def drive(ex, *, comps, tk, apply_events, started, propagate, run_ops, point, prop, adv, events: dict, at_point,
          stop, read_extra) -> RichardsonStats:
    """Step ``ex`` (an :class:`~armcosim.master.Execution` after its point 0) to the stop time, three tracks."""
    sysm = ex.system
    exp = sysm.experiment
    grid = StepGrid(exp, sysm.scenario.output.interval, events, 1.0 / 3.0)
    S, E = ex.S, ex.E
    by_slot = {i: cv for cv, i in ex.slots.items()}
    s_cvs = [by_slot[i] for i in range(len(S))]
    e_cvs = sorted(ex.extra_slots, key=ex.extra_slots.get)
    controlled = controlled_slots(ex)
    names = [f"{c}.{v}" for c, v in s_cvs + e_cvs]
    stats = RichardsonStats(rtol=exp.rtol, atol=exp.atol, step_min=grid.m_min * exp.step,
                            step_max=grid.m_max * exp.step, controlled=[names[i] for i in controlled], names=names)
    started(stats)
    idx = np.array(controlled, dtype=np.intp)
    cont_s, cont_e = _continuous(sysm, s_cvs), _continuous(sysm, e_cvs)
    save, restore, free = fmu_states(comps)

    advance = stepper(comps, tk, run_ops, propagate, adv, prop, stats)

    def start(track, t0: float) -> None:
        restore(track[0], t0)
        S[:] = track[1]
        propagate(prop, t0)

    # a track: [FMU states, S, E]; all three start from the state of point 0
    tracks = [[save(exp.start), S.copy(), E.copy()] for _ in PARTS]
    kk, m = 0, grid.m_min
    try:
        while kk < grid.N:
            if stop[0]:
                raise KeyboardInterrupt
            me, t0, t1 = grid.take(kk, m)
            k1 = kk + me
            row = k1 % grid.every == 0 or k1 == grid.N
            new: list = [None] * len(PARTS)

            def finish(level: int) -> None:
                """Track ``level`` has reached t1: events, the row's other variables, its state kept."""
                if k1 in events:
                    apply_events(events[k1], t1)
                    propagate(prop, t1)
                if row and len(E):
                    read_extra(t1)
                new[level] = [save(t1), S.copy(), E.copy()]

            # the local test from track 2's state: one step H, two of H/2 (rolled back)
            q = tracks[2]
            start(q, t0)
            advance(t0, t1, 1)
            a = S.copy()
            start(q, t0)
            advance(t0, t1, 2)
            b = S.copy()
            try:
                for level in (0, 1):
                    start(tracks[level], t0)
                    advance(t0, t1, PARTS[level])
                    finish(level)
                start(q, t0)
                advance(t0, t1, PARTS[2])
                c = S.copy()
                d = ((2.0 * c - b) - (2.0 * b - a)) / 3.0
                err = float(np.max(np.abs(d[idx]) / (exp.atol + exp.rtol * np.abs(c[idx])))) if len(idx) else 0.0
                if not math.isfinite(err):
                    err = math.inf
                if err > 1.0 and me > grid.m_min:
                    stats.rejected += 1
                    stats.rejections.append([t0, t1 - t0, err])
                    m = grid.after_rejection(me, err)
                    continue
                finish(2)
            finally:
                if new[2] is None:          # rejected (or failed): the tracks keep their states at t0
                    for tr in new:
                        if tr is not None:
                            free(tr[0], t1)
            for tr in tracks:
                free(tr[0], t0)
            tracks = new
            stats.accepted += 1
            stats.at_step_min += err > 1.0
            stats.steps.append([t1, t1 - t0, err])
            m = grid.after_acceptance(m, me, err)
            kk = k1
            # the reported values: R2 on the continuous Reals, track 2's elsewhere (S holds track 2's now)
            (s0, e0), (s1, e1), (s2, e2) = ((tr[1], tr[2]) for tr in tracks)
            S[cont_s] = 2.0 * s2[cont_s] - s1[cont_s]
            extra = e2.copy()
            extra[cont_e] = 2.0 * e2[cont_e] - e1[cont_e]
            if row:
                est = np.concatenate([np.where(cont_s, (2.0 * s2 - 3.0 * s1 + s0) / 3.0, 0.0),
                                      np.where(cont_e, (2.0 * e2 - 3.0 * e1 + e0) / 3.0, 0.0)])
                stats.estimate = est
                np.maximum(stats.estimate_max, np.abs(est), out=stats.estimate_max)
            for _what, work in at_point:
                work(t1)
            point(kk, t1, extra=extra)
    finally:
        for tr in tracks:
            free(tr[0], exp.start + kk * exp.step)
    return stats
