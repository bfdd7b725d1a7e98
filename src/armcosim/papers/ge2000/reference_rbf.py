"""References of the Ge, Huang & Lee (2000) section 4.2 closed loop (RBF neural-network control).

Two oracles for the co-simulation of ``scenarios/ge_rbf.toml`` (CoopArmsPlant +
CoopTrajectory + CoopRBFController):

* :func:`reference_ge_rbf` -- monolithic: plant (112), control law (81), weight updates
  (86)-(88) and the force integral as ONE ODE of 1805 states (4 plant, 1800 weights, z),
  integrated by :func:`scipy.integrate.solve_ivp`.  The co-simulation differs from it by
  O(h) (zero-order hold of the torques, explicit Euler of weights and z).
* :func:`sampled_reference_ge_rbf` -- the sampled-data loop the co-simulation computes
  (RK4 plant with the torques held, Euler weights), without FMI: equal to the co-simulation
  up to rounding.

Scenario (section 4.2, stated choices marked *): plant, paths and initial state as in
:mod:`armcosim.papers.ge2000.reference` (paper P*, start on the desired trajectory*, 4 pi s*);
``K_e = 20 I``, ``K = 15 I``, ``k_lambda = 15``, boundary layer 0.01, ``Gamma = 0.1``,
``Q = 0.2``, ``U = 5``; 120 nodes per network on grids over ``q in [-1.2, 1.7]`` rad,
``q' in [-1, 1]`` rad/s (``10 x 12`` for M, G; ``5 x 6 x 2 x 2`` for C)*; ``sigma^2 = 40``*;
``K_s = 0.5`` N m*; initial weights 0*.

Also here: :func:`run_summary` (the numbers docs/paper-notes.md (Ge 2000, RBF controller) quotes),
:func:`sweep` (sensitivity to the width and K_s) and :func:`controller_cost`;
``python3 -m armcosim.papers.ge2000.reference_rbf`` prints the tables of the notes (about 2 min).
"""
from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp

from ...models import coop_rbf as cr
from ...models.coop import (CoopGeometry, CoopInertia, check_P, constrained_dynamics,
                          object_from_arm, object_rates, plant_P, plant_rk4_step)
from ...models.coop_trajectory import CoopPath, desired_joint_trajectory
from .reference import GE_T_END

__all__ = ["FIELDS", "RBFSetup", "rbf_setup", "reference_ge_rbf", "sampled_reference_ge_rbf",
           "closed_loop_rhs", "run_summary", "sweep", "controller_cost", "GE_RBF_T_END"]

#: Default run length (s): the scenario's 4 pi s rounded down to the 1 ms grid.
GE_RBF_T_END = math.floor(GE_T_END * 1000.0) / 1000.0

#: Output fields, ``time`` first (units: s, rad, rad/s, rad/s^2, m, N, N s, N m, J).
FIELDS: tuple[str, ...] = (
    "time", "theta1", "theta2", "dtheta1", "dtheta2", "ddtheta1", "ddtheta2", "x", "dx", "ddx",
    "theta1_d", "theta2_d", "dtheta1_d", "dtheta2_d", "x_d",
    "e1", "e2", "r1", "r2", "lambda", "lambda_d", "e_lambda", "z", "tau1", "tau2", "f2",
    "robust1", "robust2", "V",
    "M_hat_norm", "C_hat_norm", "G_hat_norm", "M_norm", "C_norm", "G_norm",
    "M_err_norm", "C_err_norm", "G_err_norm", "Theta_norm", "B_norm", "A_norm",
)


class RBFSetup(NamedTuple):
    """Everything a reference run needs (see :func:`rbf_setup`)."""

    P: np.ndarray
    net: cr.RBFNetworks
    gains: cr.RBFGains
    path: CoopPath
    geometry: CoopGeometry
    w0: float
    q0: np.ndarray
    qd0: np.ndarray


def rbf_setup(*, parameter_set: str = "paper", P_true: Sequence[float] | None = None,
              inertia: CoopInertia = CoopInertia(), geometry: CoopGeometry = CoopGeometry(),
              path: CoopPath = CoopPath(), gains: cr.RBFGains = cr.PAPER_RBF_GAINS,
              sigma2: float = cr.DEFAULT_SIGMA2, sigma2_z: float | None = None,
              grid_q: Sequence[int] = cr.PAPER_GRID_Q, grid_z: Sequence[int] = cr.PAPER_GRID_Z,
              q_range: Sequence[float] = cr.PAPER_Q_RANGE,
              qd_range: Sequence[float] = cr.PAPER_QD_RANGE, w0: float = 0.0,
              q0: Sequence[float] | None = None, qd0: Sequence[float] | None = None) -> RBFSetup:
    """Validated scenario data of section 4.2 (defaults: ``scenarios/ge_rbf.toml``).

    Parameters
    ----------
    parameter_set : {"paper", "physical"}
        True ``P`` of the plant (ignored when ``P_true`` is given).
    sigma2, sigma2_z, grid_q, grid_z, q_range, qd_range
        Networks, see :func:`armcosim.models.coop_rbf.paper_networks`.
    w0 : float
        Initial value of every weight.
    q0, qd0 : initial ``q^1`` (rad), ``q^1'`` (rad/s); default: on the desired trajectory.

    Raises
    ------
    CoopModelError
        Invalid P, gains or networks.
    """
    P = (np.asarray(P_true, dtype=float) if P_true is not None
         else plant_P(parameter_set=parameter_set, inertia=inertia, geometry=geometry))
    check_P(P, geometry)
    cr.check_rbf_gains(gains)
    net = cr.paper_networks(sigma2=sigma2, sigma2_z=sigma2_z, grid_q=grid_q, grid_z=grid_z,
                            q_range=q_range, qd_range=qd_range)
    des = desired_joint_trajectory(0.0, path, geometry)
    return RBFSetup(P, net, gains, path, geometry, float(w0),
                    des.q if q0 is None else np.asarray(q0, dtype=float),
                    des.qd if qd0 is None else np.asarray(qd0, dtype=float))


def _weights0(s: RBFSetup, weights0: np.ndarray | None) -> np.ndarray:
    if weights0 is None:
        return cr.initial_weights(s.net, value=s.w0)
    w = np.array(weights0, dtype=float)
    if w.shape != (cr.weight_count(s.net),):
        raise ValueError(f"weights0: expected shape ({cr.weight_count(s.net)},), got {w.shape}")
    return w


def _evaluate(t: float, q, qd, w, z, s: RBFSetup):
    des = desired_joint_trajectory(t, s.path, s.geometry)
    ctl = cr.rbf_control(q, qd, des.q, des.qd, des.qdd, w, z, lambda_d=des.lambda_d, net=s.net,
                         gains=s.gains, geometry=s.geometry)
    a1, a2, lam = constrained_dynamics(q, qd, ctl.tau, s.P, s.geometry)
    return des, ctl, (a1, a2), lam


def closed_loop_rhs(t: float, y: np.ndarray, s: RBFSetup) -> np.ndarray:
    """Right-hand side of the monolithic loop: ``y = (q^1, q^1', w, z)``, (112), (81), (86)-(88)."""
    des, ctl, qdd, lam = _evaluate(t, y[0:2], y[2:4], y[4:-1], y[-1], s)
    return np.concatenate(((y[2], y[3], qdd[0], qdd[1]), cr.weight_rates(ctl, s.gains),
                           (des.lambda_d - lam,)))


def _row(out, k, t, q, qd, w, z, des, ctl, qdd, lam, s: RBFSetup) -> None:
    lq = s.net.q.size
    x = object_from_arm(q, s.geometry)
    xd, xdd = object_rates(q, qd, qdd, s.geometry)
    seg = (w[:6 * lq], w[6 * lq:9 * lq], w[9 * lq:])
    vals = (t, q[0], q[1], qd[0], qd[1], qdd[0], qdd[1], x, xd, xdd,
            des.q[0], des.q[1], des.qd[0], des.qd[1], des.x,
            ctl.e[0], ctl.e[1], ctl.r[0], ctl.r[1], lam, des.lambda_d, des.lambda_d - lam, z,
            ctl.tau[0], ctl.tau[1], ctl.tau[2], ctl.robust[0], ctl.robust[1],
            cr.tracking_energy(q, ctl.r, s.P, s.geometry),
            *cr.estimate_norms(ctl, q, qd, s.P, s.geometry),
            *(float(math.sqrt(float(v @ v))) for v in seg))
    out[k] = vals


def reference_ge_rbf(*, t_end: float = GE_RBF_T_END, dt_output: float = 0.01,
                     setup: RBFSetup | None = None, weights0: np.ndarray | None = None,
                     rtol: float = 1e-8, atol: float = 1e-10, method: str = "DOP853",
                     **setup_kw) -> np.ndarray:
    """Integrate the section 4.2 closed loop as one ODE (1805 states) and tabulate it.

    Parameters
    ----------
    t_end : float
        Run length (s); output at ``k * dt_output`` and at ``t_end``.
    dt_output : float
        Output spacing (s).
    setup : RBFSetup or None
        Scenario data; else built by :func:`rbf_setup` from ``setup_kw``.
    weights0 : ndarray or None
        Explicit initial weight vector (layout of
        :func:`~armcosim.models.coop_rbf.split_weights`); default all ``setup.w0``.
    rtol, atol, method
        Passed to :func:`scipy.integrate.solve_ivp` (the boundary layer makes the
        right-hand side only Lipschitz, so very tight tolerances buy little).

    Returns
    -------
    ndarray
        Structured array with the fields :data:`FIELDS`.

    Raises
    ------
    RuntimeError
        If the integrator fails (its message is included).
    """
    s = setup if setup is not None else rbf_setup(**setup_kw)
    n = int(round(t_end / dt_output))
    t_eval = np.array([k * dt_output for k in range(n) if k * dt_output < t_end] + [t_end])
    y0 = np.concatenate((s.q0, s.qd0, _weights0(s, weights0), [0.0]))
    sol = solve_ivp(lambda t, y: closed_loop_rhs(t, y, s), (0.0, t_end), y0, method=method,
                    t_eval=t_eval, rtol=rtol, atol=atol)
    if sol.status != 0:
        raise RuntimeError(f"reference_ge_rbf: solve_ivp failed at t = {sol.t[-1]}: {sol.message}")
    out = np.zeros(len(sol.t), dtype=[(f, float) for f in FIELDS])
    for k, t in enumerate(sol.t):
        y = sol.y[:, k]
        q, qd, w, z = y[0:2], y[2:4], y[4:-1], y[-1]
        des, ctl, qdd, lam = _evaluate(t, q, qd, w, z, s)
        _row(out, k, t, q, qd, w, z, des, ctl, qdd, lam, s)
    return out


def sampled_reference_ge_rbf(*, step: float = 1e-3, t_end: float = GE_RBF_T_END,
                             n_substeps: int = 1, output_every: int = 1,
                             setup: RBFSetup | None = None, weights0: np.ndarray | None = None,
                             timing: dict | None = None, **setup_kw) -> np.ndarray:
    """The sampled-data loop a co-simulation with communication step ``step`` computes.

    At ``t_k = k * step``: desired trajectory, control (81) from the plant state, the plant's
    ``lambda_k`` under that control (direct feedthrough).  Over ``[t_k, t_k+1]``: the plant
    advances by ``n_substeps`` RK4 steps with the torques held; the weights (86)-(88) and
    ``z`` by explicit Euler with the inputs held.

    Parameters
    ----------
    step : float
        Communication step (s); ``t_end / step`` must be an integer (within 1e-9).
    output_every : int
        Keep every ``output_every``-th communication point.
    timing : dict or None
        If given, receives ``controller_s`` (wall time in :func:`rbf_control` and
        :func:`weight_rates` plus the Euler update) and ``steps``.
    setup, weights0, setup_kw
        As :func:`reference_ge_rbf`.

    Returns
    -------
    ndarray
        One row per kept communication point, the fields :data:`FIELDS` (as
        :func:`reference_ge_rbf`).

    Raises
    ------
    ValueError
        If ``t_end`` is not a multiple of ``step``.
    RuntimeError
        If the state becomes non-finite (the time is given).
    """
    s = setup if setup is not None else rbf_setup(**setup_kw)
    n = int(round(t_end / step))
    if abs(n * step - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"sampled_reference_ge_rbf: t_end = {t_end} s is not a multiple of "
                         f"step = {step} s")
    x = (float(s.q0[0]), float(s.q0[1]), float(s.qd0[0]), float(s.qd0[1]))
    w = _weights0(s, weights0)
    z = 0.0
    h_sub = step / n_substeps
    out = np.zeros(n // output_every + 1, dtype=[(f, float) for f in FIELDS])
    spent, row = 0.0, 0
    pc = time.perf_counter
    for k in range(n + 1):
        t = k * step
        q, qd = x[0:2], x[2:4]
        des = desired_joint_trajectory(t, s.path, s.geometry)
        t0 = pc()
        ctl = cr.rbf_control(q, qd, des.q, des.qd, des.qdd, w, z, lambda_d=des.lambda_d,
                             net=s.net, gains=s.gains, geometry=s.geometry)
        spent += pc() - t0
        a1, a2, lam = constrained_dynamics(q, qd, ctl.tau, s.P, s.geometry)
        if k % output_every == 0 and row < len(out):
            _row(out, row, t, q, qd, w, z, des, ctl, (a1, a2), lam, s)
            row += 1
        if k == n:
            break
        for _ in range(n_substeps):
            x = plant_rk4_step(x, h_sub, ctl.tau, s.P, s.geometry)
        t0 = pc()
        w = w + step * cr.weight_rates(ctl, s.gains)
        spent += pc() - t0
        z = z + step * (des.lambda_d - lam)
        if not all(math.isfinite(v) for v in x):
            raise RuntimeError(f"sampled_reference_ge_rbf: non-finite plant state after t = {t} s")
    if timing is not None:
        timing["controller_s"] = spent
        timing["steps"] = n + 1
    return out[:row]


# --------------------------------------------------------------------------- analysis
def run_summary(out: np.ndarray, *, t_settle: float = 2.0, period: float = 2.0 * math.pi,
                lambda_d: float = 2.0) -> dict:
    """The numbers the paper notes quote for one run (keys are self-describing).

    Parameters
    ----------
    out : structured array
        A reference or co-simulation table with the :data:`FIELDS` names
        (``e1, e2, lambda, ...``).
    t_settle : float
        Time after which tracking is judged (s); the issue asks ``|e^1| < 2e-3`` rad.
    period : float
        Period of the combined path (s), for the per-period force and norm figures.
    lambda_d : float
        Desired force (N).

    Returns
    -------
    dict
        ``max_abs_e_after``: max over ``t >= t_settle`` of ``max(|e1|, |e2|)`` (rad);
        ``max_abs_e``: over the run; ``lambda_min/max`` (N); ``max_abs_e_lambda_first_period``,
        ``max_abs_e_lambda_after`` (N); ``rms_e_lambda_after`` (N);
        ``G_rel_err_by_period``, ``M_rel_err_by_period``, ``C_rel_err_by_period``: mean of
        ``| ||X_hat|| - ||X|| |`` over mean ``||X||`` per period (what figures 10-12 show);
        ``G_err_by_period``, ...: mean ``||X_hat - X||`` over mean ``||X||`` per period
        (element-wise estimation error).
    """
    t = out["time"]
    e = np.maximum(np.abs(out["e1"]), np.abs(out["e2"]))
    el = lambda_d - out["lambda"]
    late = t >= t_settle
    first = t < period
    res = {
        "max_abs_e_after": float(e[late].max()) if late.any() else math.nan,
        "max_abs_e": float(e.max()),
        "lambda_min": float(out["lambda"].min()), "lambda_max": float(out["lambda"].max()),
        "max_abs_e_lambda_first_period": float(np.abs(el[first]).max()),
        "max_abs_e_lambda_after": float(np.abs(el[late]).max()) if late.any() else math.nan,
        "rms_e_lambda_after": float(np.sqrt(np.mean(el[late] ** 2))) if late.any() else math.nan,
    }
    if "G_hat_norm" in out.dtype.names:
        n_per = max(1, int(round(t[-1] / period)))
        for X in ("G", "M", "C"):
            errs = []
            for p in range(n_per):
                m = (t >= p * period) & ((t < (p + 1) * period) | (p == n_per - 1))
                errs.append(float(np.mean(np.abs(out[f"{X}_hat_norm"][m] - out[f"{X}_norm"][m]))
                                  / np.mean(out[f"{X}_norm"][m])))
            res[f"{X}_rel_err_by_period"] = errs
            res[f"{X}_err_by_period"] = [
                float(np.mean(out[f"{X}_err_norm"][m]) / np.mean(out[f"{X}_norm"][m]))
                for m in ((t >= p * period) & ((t < (p + 1) * period) | (p == n_per - 1))
                          for p in range(n_per))]
    return res


def sweep(*, sigma2s: Iterable[float], Ks_values: Iterable[float], t_end: float = GE_RBF_T_END,
          step: float = 1e-3, **setup_kw) -> list[dict]:
    """Sensitivity of the sampled-data loop to the width ``sigma^2`` and the robust gain ``K_s``.

    Every combination is run with :func:`sampled_reference_ge_rbf`; the other data are the
    defaults of :func:`rbf_setup` (override them with ``setup_kw``, ``gains`` excluded).

    Returns
    -------
    list of dict
        One :func:`run_summary` per combination, plus ``sigma2``, ``Ks`` and ``status``
        (``"ok"`` or the error message of a failed run).
    """
    rows = []
    for s2 in sigma2s:
        for ks in Ks_values:
            gains = cr.PAPER_RBF_GAINS._replace(Ks=(float(ks), float(ks)))
            row = {"sigma2": float(s2), "Ks": float(ks)}
            try:
                out = sampled_reference_ge_rbf(step=step, t_end=t_end, setup=rbf_setup(
                    gains=gains, sigma2=s2, **setup_kw), output_every=10)
                row.update(run_summary(out), status="ok")
            except (RuntimeError, ValueError) as exc:
                row["status"] = str(exc)
            rows.append(row)
    return rows


# ------------------------------------------------------------------- tables of the notes
def controller_cost(*, repeats: int = 5, number: int = 2000) -> dict:
    """Wall time of one controller evaluation plus estimate update (s), best of ``repeats``.

    Returns
    -------
    dict
        ``rbf``: :func:`~armcosim.models.coop_rbf.rbf_control` + :func:`weight_rates` + Euler;
        ``model_based``: ``adaptive_control`` + ``adaptation_rate`` + Euler (section 3.1).
    """
    import timeit

    from ...models import coop_control as cc
    from ...models.coop import PAPER_P_HAT0
    net = cr.paper_networks()
    g = cr.PAPER_RBF_GAINS
    d = desired_joint_trajectory(0.3)
    q, qd = (1.1, 0.9), (0.3, -0.2)
    w = np.random.default_rng(0).normal(scale=0.01, size=cr.weight_count(net))
    ph = np.array(PAPER_P_HAT0)

    def rbf():
        c = cr.rbf_control(q, qd, d.q, d.qd, d.qdd, w, 0.1, lambda_d=2.0, net=net, gains=g)
        return w + 1e-3 * cr.weight_rates(c, g)

    def mb():
        c = cc.adaptive_control(q, qd, d.q, d.qd, d.qdd, ph, 0.1, lambda_d=2.0)
        return ph + 1e-3 * cc.adaptation_rate(c.Psi_r, c.L, c.r)

    return {name: min(timeit.repeat(f, number=number, repeat=repeats)) / number
            for name, f in (("rbf", rbf), ("model_based", mb))}


def _print_tables(periods: int = 20) -> None:
    """Print the side-by-side, long-run and sweep tables of docs/paper-notes.md (Ge 2000, RBF controller)."""
    from .reference import sampled_reference_ge
    T = GE_RBF_T_END
    nn = sampled_reference_ge_rbf(t_end=T)
    mb = sampled_reference_ge(step=1e-3, t_end=T)
    print("| | RBF (81) | model-based (34) |\n|---|---|---|")
    for key, label in (("max_abs_e", "max |e| over the run (rad)"),
                       ("max_abs_e_after", "max |e| for t >= 2 s (rad)"),
                       ("lambda_min", "lambda min (N)"), ("lambda_max", "lambda max (N)"),
                       ("max_abs_e_lambda_first_period", "max |e_lambda|, first period (N)"),
                       ("max_abs_e_lambda_after", "max |e_lambda|, t >= 2 s (N)"),
                       ("rms_e_lambda_after", "rms e_lambda, t >= 2 s (N)")):
        print(f"| {label} | {run_summary(nn)[key]:.3g} | {run_summary(mb)[key]:.3g} |")
    cost = controller_cost()
    print(f"| controller function per step (us) | {cost['rbf'] * 1e6:.1f} | {cost['model_based'] * 1e6:.1f} |")
    Tl = math.floor(periods * 2 * math.pi * 1000) / 1000
    nn = sampled_reference_ge_rbf(t_end=Tl, output_every=10)
    mb = sampled_reference_ge(step=1e-3, t_end=Tl, output_every=10)
    print("\n| period | RBF max abs e (rad) | MB max abs e | RBF max abs e_lambda (N) | MB max abs e_lambda |"
          " RBF rms e_lambda | MB rms e_lambda | ||M^-M||/||M|| | ||C^-C||/||C|| | ||G^-G||/||G|| | ||G^||/||G|| |")
    print("|" + "---|" * 11)
    for p in range(periods):
        rows = []
        for o in (nn, mb):
            t = o["time"]
            m = (t >= p * 2 * math.pi) & (t < (p + 1) * 2 * math.pi)
            el = np.abs(o["lambda"][m] - 2.0)
            rows.append((float(np.max(np.maximum(np.abs(o["e1"][m]), np.abs(o["e2"][m])))),
                         float(el.max()), float(np.sqrt(np.mean(el ** 2))), m))
        m = rows[0][3]
        rel = [float(np.mean(nn[f"{X}_err_norm"][m]) / np.mean(nn[f"{X}_norm"][m])) for X in "MCG"]
        gr = float(np.mean(nn["G_hat_norm"][m]) / np.mean(nn["G_norm"][m]))
        print(f"| {p + 1} | {rows[0][0]:.2g} | {rows[1][0]:.2g} | {rows[0][1]:.3f} | {rows[1][1]:.3f} | "
              f"{rows[0][2]:.3f} | {rows[1][2]:.3f} | {rel[0]:.2f} | {rel[1]:.2f} | {rel[2]:.1f} | {gr:.1f} |")
    rows = sweep(sigma2s=[0.025, 0.25, 2.5, 10.0, 40.0, 400.0], Ks_values=[0.0, 0.5, 1.0, 2.0, 4.0])
    print("\n| sigma^2 | K_s (N m) | max |e|, t >= 2 s (rad) | lambda range (N) | rms e_lambda, t >= 2 s (N) |"
          " mean ||M^-M||/||M||, 2nd period | mean ||G^-G||/||G||, 2nd period |")
    print("|" + "---|" * 7)
    for r in rows:
        if r["status"] != "ok":
            print(f"| {r['sigma2']:g} | {r['Ks']:g} | failed: {r['status']} | | | | |")
            continue
        print(f"| {r['sigma2']:g} | {r['Ks']:g} | {r['max_abs_e_after']:.2g} | "
              f"[{r['lambda_min']:.2f}, {r['lambda_max']:.2f}] | {r['rms_e_lambda_after']:.3f} | "
              f"{r['M_err_by_period'][-1]:.2f} | {r['G_err_by_period'][-1]:.1f} |")


if __name__ == "__main__":
    _print_tables()
