"""Monolithic reference for the Fotouhi 1999 closed loop: one ODE, scipy ``solve_ivp``.

Plant (eq. 1-2), ellipse trajectory (36) with exact inverse kinematics, computed-torque
law (5)-(6) and update law (31) with Γ(t) of (34) are integrated together as a single
continuous-time system with tight tolerances; parameter resets (32)-(33) are terminal
events, and a scenario's timed events split the integration. It uses the same equations
package (``armcosim.models``) as the FMUs but none of the FMI or master code: it reads the
same :class:`~armcosim.scenario.Scenario` the master runs (the one reader, FMUs found on the
one search path, ``armcosim.scenario.search``) and takes default parameter values from the
FMUs' modelDescription start values, so it sees exactly the system the co-simulation runs,
without running it.

This is the oracle the co-simulation tests compare against: the co-simulation holds the
torque and the measured acceleration over each communication step (zero-order hold), so it
agrees with this reference to O(h).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from ...models import adaptive, gains, kinematics, tlrm
from ...scenario import Scenario
from ..values import role_values, scenario_of

PLANT_MODEL = "TwoLinkArm"
TRAJECTORY_MODEL = "EllipseTrajectory"
CONTROLLER_MODEL = "AdaptiveComputedTorque"
_N = len(tlrm.LINEAR_PARAMETERS)
#: Role of each model (the hand-written C twins in fmus/c/: the same interface and equations).
ROLES = {PLANT_MODEL: "plant", TRAJECTORY_MODEL: "trajectory", CONTROLLER_MODEL: "controller",
         PLANT_MODEL + "C": "plant", TRAJECTORY_MODEL + "C": "trajectory", CONTROLLER_MODEL + "C": "controller"}


@dataclass
class FotouhiSetup:
    """Everything the reference needs, in plain values (SI units)."""

    plant: dict
    trajectory: dict
    controller: dict
    start: float
    stop: float
    step: float
    events: list = field(default_factory=list)        # (time, role, variable, value)
    names: dict = field(default_factory=dict)         # role -> instance name


def load_setup(scenario: str | Path | Scenario, *, fmu_path: str | Path | None = None,
               stop: float | None = None, step: float | None = None) -> FotouhiSetup:
    """The Fotouhi closed loop of a scenario, in plain values (defaults from the FMUs).

    Parameters
    ----------
    scenario : path-like or Scenario
        A scenario file (read with :func:`armcosim.scenario.load_scenario`, the one
        reader, FMUs found on its search path) or a loaded :class:`~armcosim.scenario.Scenario`.
    fmu_path : path-like, optional
        A folder searched for the FMUs (as ``--fmu-path``); only with a file.
    stop, step : float, optional
        Override the experiment's stop time and step (s); only with a file.

    Returns
    -------
    FotouhiSetup
        Each role's parameters: the modelDescription's start values, then the scenario's
        settings; the timed events as ``(time, role, variable, value)``.

    Raises
    ------
    ScenarioError
        From the reader (a bad file, an FMU not found).
    ValueError
        A component that is not a plant, trajectory or controller of this loop.
    """
    rv = role_values(scenario_of(scenario, fmu_path=fmu_path, stop=stop, step=step), ROLES, what="Fotouhi")
    exp = rv.scenario.experiment
    return FotouhiSetup(rv.values["plant"], rv.values["trajectory"], rv.values["controller"],
                        float(exp.start), float(exp.stop), float(exp.step),
                        [(t, role, var, float(value)) for t, role, var, value in rv.events], rv.names)


class ClosedLoop:
    """Right-hand side of the closed loop, built from a setup."""

    def __init__(self, s: FotouhiSetup):
        self.s = s
        self.refresh()

    def refresh(self):
        P, T, C = self.s.plant, self.s.trajectory, self.s.controller
        self.arm = tlrm.ArmParameters(l1=P["l1"], l2=P["l2"], lc1=P["lc1"], lc2=P["lc2"],
                                      m1=P["m1"], m2=P["m2"], I1=P["I1"], I2=P["I2"],
                                      m_a=P["m_a"], m_b=P["m_b"], g=P["g"],
                                      fv1=P["fv[1]"], fv2=P["fv[2]"], fc1=P["fc[1]"], fc2=P["fc[2]"])
        self.p = tlrm.base_parameters(self.arm)
        #: the true values of the linear parameters for e_Phi: the plant's (its parameters and
        #: events), never the controller's p_true, so e_Phi here is an oracle of the one truth
        self.truth = self.arm.linear_values()
        self.fr = tlrm.friction_of(self.arm)
        self.traj = (T["y0"], T["z0"], T["a"], T["b"], T["theta"], T["omega"], T["l1"], T["l2"],
                     int(T["elbow"]))
        self.kp = (C["kp[1]"], C["kp[2]"])
        self.kv = (C["kv[1]"], C["kv[2]"])
        self.psi = tuple(C[f"psi[{j}]"] if C[f"psi[{j}]"] > 0 else gains.default_psi(self.kp[j - 1], self.kv[j - 1])
                         for j in (1, 2))
        self.geom = (C["l1"], C["l2"], C["lc1"], C["lc2"])
        self.gc = C["g"]
        self.est = tuple(i for i in range(_N) if C[f"estimate[{i + 1}]"])
        self.known = [C[f"p_hat0[{i + 1}]"] for i in range(_N)]
        self.low = [C[f"p_low[{i + 1}]"] for i in range(_N)]
        self.high = [C[f"p_high[{i + 1}]"] for i in range(_N)]
        self.delta = C["delta"]
        self.gam = [(C[f"gamma0[{i + 1}]"], C[f"R1[{i + 1}]"], C[f"gamma_max[{i + 1}]"]) for i in range(_N)]
        self.alpha = C["alpha"]

    def gammas(self, t):
        return [adaptive.gamma_at(t, g0, r1, self.alpha, gm) for g0, r1, gm in self.gam]

    def theta(self, y):
        th = list(self.known)
        for k, i in enumerate(self.est):
            th[i] = y[4 + k]
        return th

    def signals(self, t, y):
        q = kinematics.ellipse_joint_trajectory(t, *self.traj)
        th = self.theta(y)
        e1, e2, de1, de2 = q[0] - y[0], q[1] - y[1], q[2] - y[2], q[3] - y[3]
        tau1, tau2, m11, m12, m22 = adaptive.computed_torque(
            y[0], y[1], y[2], y[3], e1, e2, de1, de2, q[4], q[5], self.kp, self.kv, th,
            self.geom, self.gc)
        dd = tlrm.forward_dynamics(y[0], y[1], y[2], y[3], tau1, tau2, self.p, self.arm.g, self.fr)
        ef1, ef2 = de1 + self.psi[0] * e1, de2 + self.psi[1] * e2
        return q, th, (e1, e2, de1, de2), (tau1, tau2), (m11, m12, m22), dd, (ef1, ef2)

    def rhs(self, t, y):
        q, th, e, tau, m, dd, ef = self.signals(t, y)
        gm = self.gammas(t)
        rates = adaptive.parameter_rate(y[0], y[1], y[2], y[3], dd[0], dd[1], ef[0], ef[1],
                                        m[0], m[1], m[2], [gm[i] for i in self.est], self.est,
                                        self.geom, self.gc)
        return [y[2], y[3], dd[0], dd[1], *rates]


def simulate(setup: FotouhiSetup, *, rtol: float = 1e-10, atol: float = 1e-12,
             method: str = "DOP853") -> dict:
    """Integrate the closed loop; returns time series on the grid start + k*step.

    Keys: ``time``, ``phi``, ``dphi``, ``ddphi``, ``phi_d``, ``tau``, ``p_hat`` (estimated
    entries, columns in slot order), ``e``, ``de``, ``e_x``, ``e_Phi``, ``tip``, ``tip_d``,
    ``resets`` (list of (time, slot, value)).
    """
    setup = FotouhiSetup(dict(setup.plant), dict(setup.trajectory), dict(setup.controller),
                         setup.start, setup.stop, setup.step, list(setup.events), dict(setup.names))
    loop = ClosedLoop(setup)
    n = int(round((setup.stop - setup.start) / setup.step))
    grid = setup.start + setup.step * np.arange(n + 1)
    P = setup.plant
    y = [P["phi0[1]"], P["phi0[2]"], P["dphi0[1]"], P["dphi0[2]"]] + [loop.known[i] for i in loop.est]
    segments = []          # (t_from, t_to, dense solution, loop parameters snapshot)
    resets = []
    t = setup.start
    pending = list(setup.events)

    while t < setup.stop - 1e-12:
        while pending and pending[0][0] <= t + 1e-12:
            _, role, var, value = pending.pop(0)
            getattr(setup, role)[var] = value
            loop.refresh()
        t_end = min(pending[0][0], setup.stop) if pending else setup.stop
        sol = solve_ivp(loop.rhs, (t, t_end), y, method=method, rtol=rtol, atol=atol,
                        dense_output=True, events=reset_events(loop) or None)
        if sol.status < 0:
            raise RuntimeError(f"reference integration failed at t = {sol.t[-1]}: {sol.message}")
        segments.append((t, sol.t[-1], sol.sol, _snapshot(setup)))
        y = list(sol.y[:, -1])
        t = float(sol.t[-1])
        if sol.status == 1:                        # a reset event
            apply_resets(loop, t, y, resets)
    return _sample(grid, segments, setup, resets)


def reset_events(loop: ClosedLoop) -> list:
    """Terminal events of the resets (32)-(33): an estimate crossing ``low - delta`` downwards
    or ``high + delta`` upwards (state ``y[4 + k]`` is the k-th estimated slot)."""
    evs = []
    for k, i in enumerate(loop.est):
        lo = loop.low[i] - loop.delta
        hi = loop.high[i] + loop.delta

        def below(tt, yy, k=k, lo=lo):
            return yy[4 + k] - lo
        below.terminal, below.direction = True, -1

        def above(tt, yy, k=k, hi=hi):
            return yy[4 + k] - hi
        above.terminal, above.direction = True, 1
        evs += [below, above]
    return evs


def apply_resets(loop: ClosedLoop, t: float, y: list, resets: list) -> None:
    """At a reset event: reset the estimates beyond their band (in ``y``, in place), append
    ``(t, slot, value)`` to ``resets``; raise if the resets repeat without time passing."""
    n_before = len(resets)
    for k, i in enumerate(loop.est):
        if y[4 + k] <= loop.low[i] - loop.delta + 1e-9:
            y[4 + k] = loop.low[i]
            resets.append((t, i + 1, loop.low[i]))
        elif y[4 + k] >= loop.high[i] + loop.delta - 1e-9:
            y[4 + k] = loop.high[i]
            resets.append((t, i + 1, loop.high[i]))
    # with delta = 0 the reset target lies on the reset threshold: an estimate pushed
    # outwards is reset again at once, forever (Zeno); eq. (13) needs delta > 0
    if n_before >= 10 and len(resets) > n_before and t - resets[n_before - 10][0] <= 1e-9:
        _, slot, value = resets[-1]
        raise RuntimeError(
            f"reference: p_hat[{slot}] is reset to {value} again and again at t = {t:.9g} s "
            f"(delta = {loop.delta}: the reset value is on the reset threshold); eqs. (13), "
            f"(32)-(33) need delta > 0 for the continuous reference")


def _snapshot(setup):
    return ({**setup.plant}, {**setup.trajectory}, {**setup.controller})


def _sample(grid, segments, setup, resets):
    out = {k: [] for k in ("phi", "dphi", "ddphi", "phi_d", "tau", "p_hat", "e", "de", "e_x",
                           "e_Phi", "tip", "tip_d")}
    seg_i = 0
    loop = None
    for t in grid:
        while seg_i < len(segments) - 1 and t > segments[seg_i][1] + 1e-12:
            seg_i += 1
            loop = None
        t0, t1, dense, snap = segments[seg_i]
        if loop is None:
            tmp = FotouhiSetup(*snap, setup.start, setup.stop, setup.step)
            loop = ClosedLoop(tmp)
        y = dense(min(max(t, t0), t1))
        q, th, e, tau, m, dd, ef = loop.signals(t, y)
        gm = loop.gammas(t)
        out["phi"].append(y[:2]); out["dphi"].append(y[2:4]); out["ddphi"].append(dd)
        out["phi_d"].append(q[:2]); out["tau"].append(tau); out["p_hat"].append(y[4:])
        out["e"].append(e[:2]); out["de"].append(e[2:])
        out["e_x"].append(gains.tracking_norm(e[:2], e[2:], loop.kp, loop.kv, loop.psi))
        out["e_Phi"].append(adaptive.estimation_norm(
            [loop.truth[i] for i in loop.est], list(y[4:]), [gm[i] for i in loop.est]))
        out["tip"].append(kinematics.forward_kinematics(y[0], y[1], loop.arm.l1, loop.arm.l2))
        out["tip_d"].append(q[6:8])
    res = {k: np.asarray(v, dtype=float) for k, v in out.items()}
    res["time"] = grid
    res["resets"] = resets
    return res


def columns(res: dict, setup: FotouhiSetup) -> dict:
    """Reference series under the co-simulation's column names (``instance.variable``)."""
    c, p = setup.names["controller"], setup.names["plant"]
    out = {"time": res["time"]}
    for j in (1, 2):
        out[f"{p}.phi[{j}]"] = res["phi"][:, j - 1]
        out[f"{p}.dphi[{j}]"] = res["dphi"][:, j - 1]
        out[f"{c}.tau[{j}]"] = res["tau"][:, j - 1]
        out[f"{c}.e[{j}]"] = res["e"][:, j - 1]
        out[f"{c}.de[{j}]"] = res["de"][:, j - 1]
    loop = ClosedLoop(setup)
    for k, i in enumerate(loop.est):
        out[f"{c}.p_hat[{i + 1}]"] = res["p_hat"][:, k]
    out[f"{c}.e_x"] = res["e_x"]
    out[f"{c}.e_Phi"] = res["e_Phi"]
    out[f"{p}.tip_y"] = res["tip"][:, 0]
    out[f"{p}.tip_z"] = res["tip"][:, 1]
    return out
