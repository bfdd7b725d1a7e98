"""Efficient monolithic reference for the Fotouhi 1999 closed loop.

The same closed loop as :mod:`armcosim.papers.fotouhi1999.reference` (plant eq. 1-2, ellipse (36) with exact
inverse kinematics, control law (5)-(6), update law (31) with Γ(t) of (34), resets
(32)-(33) as terminal events, a scenario's timed events splitting the integration), read
from the same scenario file with the same :func:`reference.load_setup`, solved with the same
integrator and tolerances (DOP853, rtol 1e-10, atol 1e-12), and sampled on the same grid;
independent of the FMI and master code. What a user who weighs co-simulation against one
monolithic solve would write:

* the right-hand side works on Python floats (``y.tolist()`` once per call, constants bound
  once, Γ evaluated only for the estimated slots and only when it varies), calling the
  scalar equations of :mod:`armcosim.models` in the same order as the project reference, so
  it returns the same doubles and the solver takes the same steps;
* the outputs are computed once over the whole grid with numpy from the dense output
  (:mod:`armcosim.models.vectorised`), not one Python call per grid point.

Against :mod:`armcosim.papers.fotouhi1999.reference` (the test oracle): the states come from the same dense
output, so they agree to rounding; the outputs differ only by numpy's element-wise
cos/sin/arccos versus libm's (an ulp) -- ``tests/unit/test_reference_fast.py`` bounds the
difference at 1e-12 relative to each signal's range.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from . import reference
from ...models import adaptive, gains, kinematics, tlrm, vectorised

load_setup = reference.load_setup
FotouhiSetup = reference.FotouhiSetup
_N = len(tlrm.LINEAR_PARAMETERS)


class _Loop:
    """Constants of the closed loop for one segment (between timed events)."""

    def __init__(self, s: FotouhiSetup):
        base = reference.ClosedLoop(s)          # the parameter bookkeeping, shared with the project reference
        self.base = base
        self.p, self.fr, self.g = base.p, base.fr, base.arm.g
        self.traj = base.traj
        self.kp, self.kv, self.psi = base.kp, base.kv, base.psi
        self.geom, self.gc = base.geom, base.gc
        self.est = base.est
        self.known = list(base.known)
        self.alpha = base.alpha
        self.gam_est = [base.gam[i] for i in self.est]
        self.gm_const = (None if self.alpha != 0.0 else
                         [adaptive.gamma_at(0.0, g0, r1, 0.0, gm) for g0, r1, gm in self.gam_est])
        self.p_true = [base.truth[i] for i in self.est]      # the plant's values (one truth)

    def rhs(self, t, y):
        x0, x1, x2, x3, *ps = y.tolist()
        th = self.known[:]
        for k, i in enumerate(self.est):
            th[i] = ps[k]
        q0, q1, q2, q3, q4, q5, _, _ = kinematics.ellipse_joint_trajectory(t, *self.traj)
        e1, e2, de1, de2 = q0 - x0, q1 - x1, q2 - x2, q3 - x3
        tau1, tau2, m11, m12, m22 = adaptive.computed_torque(
            x0, x1, x2, x3, e1, e2, de1, de2, q4, q5, self.kp, self.kv, th, self.geom, self.gc)
        dd1, dd2 = tlrm.forward_dynamics(x0, x1, x2, x3, tau1, tau2, self.p, self.g, self.fr)
        psi = self.psi
        gm = self.gm_const
        if gm is None:
            a = self.alpha
            gm = [adaptive.gamma_at(t, g0, r1, a, gmax) for g0, r1, gmax in self.gam_est]
        rates = adaptive.parameter_rate(x0, x1, x2, x3, dd1, dd2, de1 + psi[0] * e1, de2 + psi[1] * e2,
                                        m11, m12, m22, gm, self.est, self.geom, self.gc)
        return [x2, x3, dd1, dd2, *rates]

    def outputs(self, t: np.ndarray, Y: np.ndarray) -> dict:
        """Every output of :func:`reference.simulate` at the times ``t`` (states ``Y``: n x m)."""
        v = vectorised
        x0, x1, x2, x3 = Y[0], Y[1], Y[2], Y[3]
        q = v.ellipse_joint_trajectory(t, *self.traj)
        th = [np.full_like(t, c) for c in self.known]
        for k, i in enumerate(self.est):
            th[i] = Y[4 + k]
        e1, e2, de1, de2 = q[0] - x0, q[1] - x1, q[2] - x2, q[3] - x3
        tau1, tau2, _, _, _ = v.computed_torque(x0, x1, x2, x3, e1, e2, de1, de2, q[4], q[5], self.kp, self.kv,
                                                th, self.geom, self.gc)
        dd1, dd2 = v.forward_dynamics(x0, x1, x2, x3, tau1, tau2, self.p, self.g, self.fr)
        gm = [v.gamma_at(t, g0, r1, self.alpha, gmax) for g0, r1, gmax in self.gam_est]
        l1, l2 = self.base.arm.l1, self.base.arm.l2
        return {
            "phi": np.column_stack([x0, x1]), "dphi": np.column_stack([x2, x3]),
            "ddphi": np.column_stack([dd1, dd2]), "phi_d": np.column_stack([q[0], q[1]]),
            "tau": np.column_stack([tau1, tau2]), "p_hat": Y[4:].T.reshape(len(t), len(self.est)),
            "e": np.column_stack([e1, e2]), "de": np.column_stack([de1, de2]),
            "e_x": gains.tracking_norm((e1, e2), (de1, de2), self.kp, self.kv, self.psi) + 0.0 * t,
            "e_Phi": adaptive.estimation_norm(self.p_true, [Y[4 + k] for k in range(len(self.est))], gm) + 0.0 * t,
            "tip": np.column_stack(v.forward_kinematics(x0, x1, l1, l2)),
            "tip_d": np.column_stack([q[6], q[7]]),
        }


def simulate(setup: FotouhiSetup, *, rtol: float = 1e-10, atol: float = 1e-12,
             method: str = "DOP853") -> dict:
    """Integrate the closed loop; the same keys as :func:`reference.simulate`."""
    setup = FotouhiSetup(dict(setup.plant), dict(setup.trajectory), dict(setup.controller),
                         setup.start, setup.stop, setup.step, list(setup.events), dict(setup.names))
    n = int(round((setup.stop - setup.start) / setup.step))
    grid = setup.start + setup.step * np.arange(n + 1)
    loop = _Loop(setup)
    P = setup.plant
    y = [P["phi0[1]"], P["phi0[2]"], P["dphi0[1]"], P["dphi0[2]"]] + [loop.known[i] for i in loop.est]
    segments = []              # (t_from, t_to, dense solution, loop of the segment)
    resets = []
    t = setup.start
    pending = list(setup.events)
    changed = False
    while t < setup.stop - 1e-12:
        while pending and pending[0][0] <= t + 1e-12:
            _, role, var, value = pending.pop(0)
            getattr(setup, role)[var] = value
            changed = True
        if changed:
            loop = _Loop(FotouhiSetup(dict(setup.plant), dict(setup.trajectory), dict(setup.controller),
                                      setup.start, setup.stop, setup.step))
            changed = False
        t_end = min(pending[0][0], setup.stop) if pending else setup.stop
        sol = solve_ivp(loop.rhs, (t, t_end), y, method=method, rtol=rtol, atol=atol,
                        dense_output=True, events=reference.reset_events(loop.base) or None)
        if sol.status < 0:
            raise RuntimeError(f"reference integration failed at t = {sol.t[-1]}: {sol.message}")
        segments.append((t, float(sol.t[-1]), sol.sol, loop))
        y = list(sol.y[:, -1])
        t = float(sol.t[-1])
        if sol.status == 1:
            reference.apply_resets(loop.base, t, y, resets)
    return _sample(grid, segments, resets)


def _sample(grid, segments, resets) -> dict:
    # grid point -> segment as reference._sample assigns it: the first whose end is not
    # more than 1e-12 before the point (the last for points beyond)
    ends = np.array([s[1] for s in segments])
    seg_of = np.minimum(np.searchsorted(ends + 1e-12, grid, side="left"), len(segments) - 1)
    parts = []
    for i, (t0, t1, dense, loop) in enumerate(segments):
        idx = np.flatnonzero(seg_of == i)
        if not len(idx):
            continue
        t = grid[idx]
        Y = dense(np.clip(t, t0, t1))
        parts.append((idx, loop.outputs(t, Y)))
    keys = parts[0][1].keys()
    res = {}
    for k in keys:
        first = parts[0][1][k]
        out = np.empty((len(grid),) + first.shape[1:])
        for idx, o in parts:
            out[idx] = o[k]
        res[k] = out
    res["time"] = grid
    res["resets"] = resets
    return res


columns = reference.columns
