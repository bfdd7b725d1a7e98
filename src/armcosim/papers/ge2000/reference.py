"""Monolithic reference of the Ge, Huang & Lee (2000) section 4.1 closed loop (scipy).

One ODE holds plant, controller and adaptation law together, integrated by
:func:`scipy.integrate.solve_ivp` with tight tolerances; it is the oracle the
co-simulation (CoopArmsPlant + CoopTrajectory + CoopAdaptiveController FMUs) is
compared with.

State (13): ``theta1, theta2`` (rad), ``theta1', theta2'`` (rad/s) -- the independent
coordinates ``q^1`` of the reduced model (112), so the constraint (101) holds by
construction --; ``P_hat`` (7) of the adaptation law (42); ``z = int e_lambda dt``
(N s) of the control law (34); and ``D = int r^T K r dt`` (J), which makes the
Lyapunov identity ``V(t) + D(t) = V(0)`` (from (47)) checkable.

Scenario (section 4.1, stated choices marked *):

* geometry ``d1 = d2 = 0.3, l1 = l2 = 0.15, a = 0.2, b = 0.5`` m; ``m1 = m2 = 0.1`` kg,
  ``M2 = 0.2`` kg, ``I1 = I2 = 0.3`` kg m^2, ``g = 9.8`` m/s^2;
* true P: ``parameter_set="paper"`` (printed P, default*) or ``"physical"``;
* ``P_hat(0) = [0.2 0.01 0.4 0.4 0.1 0.2 0.2]``; ``K_e = 20 I``, ``K = 15 I``,
  ``k_lambda = 15``, ``Gamma = 15 I``; ``lambda_d = 2`` N;
* paths (113), (114); elbow branch ``s2 > 0`` (*, the branch inside the paper's
  stated joint range);
* initial state*: on the desired trajectory, ``q^1(0) = q_d^1(0)``,
  ``q^1'(0) = q_d^1'(0)`` (so the object starts with ``x(0) = x_d(0)``,
  ``x'(0) = x_d'(0)``), ``z(0) = 0``; the error is driven by ``P_hat(0) != P`` alone.
  (Starting at rest instead gives ``max |e^1| = 1.2e-3`` rad after 1 s and a
  transient ``lambda`` down to -4.9 N: see docs/paper-notes.md (Ge 2000));
* run length*: ``t_end = 4 pi`` s (two periods of the combined path).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.integrate import solve_ivp

from ...models.coop import (CoopGeometry, CoopInertia, PAPER_P_HAT0, check_P, plant_rk4_step,
                          constrained_dynamics, constraint_residuals, dynamics_residual,
                          object_from_arm, object_rates, plant_P, tip_in_object, tip_position)
from ...models.coop_control import (PAPER_GAINS, CoopGains, adaptation_rate, adaptive_control,
                                  check_gains, lyapunov)
from ...models.coop_trajectory import CoopPath, desired_joint_trajectory

__all__ = ["GE_T_END", "reference_ge", "sampled_reference_ge", "closed_loop_rhs",
           "initial_state", "FIELDS"]

#: Default run length (s): two periods 2 pi of the combined path (113)-(114).
GE_T_END = 4.0 * math.pi

#: Names of the output fields, in order (``time`` first).
FIELDS: tuple[str, ...] = (
    "time", "theta1", "theta2", "dtheta1", "dtheta2", "ddtheta1", "ddtheta2",
    "x", "dx", "ddx", "xc", "yc", "xco", "yco",
    "theta1_d", "theta2_d", "dtheta1_d", "dtheta2_d", "x_d", "xco_d",
    "e1", "e2", "r1", "r2", "lambda", "lambda_d", "e_lambda", "z",
    "tau1", "tau2", "f2",
    "p_hat1", "p_hat2", "p_hat3", "p_hat4", "p_hat5", "p_hat6", "p_hat7",
    "V", "D", "phi", "dphi", "ddphi", "dyn_residual",
)


def initial_state(*, path: CoopPath = CoopPath(), geometry: CoopGeometry = CoopGeometry(),
                  q0: Sequence[float] | None = None, qd0: Sequence[float] | None = None,
                  P_hat0: Sequence[float] = PAPER_P_HAT0) -> np.ndarray:
    """Initial 13-state: ``q0`` (default ``q_d^1(0)``), ``qd0`` (default ``q_d^1'(0)``),
    ``P_hat0``, ``z = 0``, ``D = 0``."""
    des = desired_joint_trajectory(0.0, path, geometry)
    q = des.q if q0 is None else np.asarray(q0, dtype=float)
    qd = des.qd if qd0 is None else np.asarray(qd0, dtype=float)
    return np.concatenate([q, qd, np.asarray(P_hat0, dtype=float), [0.0, 0.0]])


def _evaluate(t: float, y: np.ndarray, P: np.ndarray, gains: CoopGains, path: CoopPath,
              geometry: CoopGeometry):
    des = desired_joint_trajectory(t, path, geometry)
    q, qd = y[0:2], y[2:4]
    P_hat, z = y[4:11], y[11]
    ctl = adaptive_control(q, qd, des.q, des.qd, des.qdd, P_hat, z, lambda_d=des.lambda_d,
                           gains=gains, geometry=geometry)
    a1, a2, lam = constrained_dynamics(q, qd, ctl.tau, P, geometry)
    return des, ctl, (a1, a2), lam


def closed_loop_rhs(t: float, y: np.ndarray, *, P: np.ndarray, gains: CoopGains = PAPER_GAINS,
                    path: CoopPath = CoopPath(), geometry: CoopGeometry = CoopGeometry()
                    ) -> np.ndarray:
    """Right-hand side of the monolithic closed loop (112) + (34) + (42).

    Parameters
    ----------
    t : float
        Time (s).
    y : ndarray (13,)
        See the module docstring.
    P : ndarray (7,)
        True parameters of the plant.

    Returns
    -------
    ndarray (13,)
    """
    des, ctl, qdd, lam = _evaluate(t, y, P, gains, path, geometry)
    dy = np.empty(13)
    dy[0:2] = y[2:4]
    dy[2:4] = qdd
    dy[4:11] = adaptation_rate(ctl.Psi_r, ctl.L, ctl.r, gains)
    dy[11] = des.lambda_d - lam
    r = ctl.r
    dy[12] = gains.K[0] * r[0] * r[0] + gains.K[1] * r[1] * r[1]
    return dy


def reference_ge(*, t_end: float = GE_T_END, dt_output: float = 0.01,
                 parameter_set: str = "paper", P_true: Sequence[float] | None = None,
                 inertia: CoopInertia = CoopInertia(), geometry: CoopGeometry = CoopGeometry(),
                 path: CoopPath = CoopPath(), gains: CoopGains = PAPER_GAINS,
                 P_hat0: Sequence[float] = PAPER_P_HAT0,
                 q0: Sequence[float] | None = None, qd0: Sequence[float] | None = None,
                 rtol: float = 1e-10, atol: float = 1e-12, method: str = "DOP853",
                 ) -> np.ndarray:
    """Integrate the section 4.1 closed loop and return its time series.

    Parameters
    ----------
    t_end : float
        Run length (s); output at ``k * dt_output``, ``k = 0..round(t_end/dt_output)``
        (the last point is ``t_end`` itself).
    dt_output : float
        Output spacing (s).
    parameter_set : {"paper", "physical"}
        Which true ``P`` the plant uses (ignored when ``P_true`` is given).
    P_true : sequence of 7 floats or None
        Explicit true ``P``.
    inertia, geometry, path, gains, P_hat0, q0, qd0
        Scenario data; see the module docstring for the defaults.
    rtol, atol, method
        Passed to :func:`scipy.integrate.solve_ivp`.

    Returns
    -------
    ndarray
        Structured array with the fields :data:`FIELDS` (``time`` first; units: s, rad,
        rad/s, rad/s^2, m, N, N s, N m, J).  ``V`` is (43), ``D = int r^T K r``,
        ``phi, dphi, ddphi`` the constraint (101) and its derivatives, ``dyn_residual``
        the max-norm of the unreduced equations (16) at the solution.

    Raises
    ------
    RuntimeError
        If the integrator fails (its message is included).
    """
    P = np.asarray(P_true, dtype=float) if P_true is not None else plant_P(
        parameter_set=parameter_set, inertia=inertia, geometry=geometry)
    check_P(P, geometry)
    check_gains(gains)
    n = int(round(t_end / dt_output))
    t_eval = np.array([k * dt_output for k in range(n)] + [t_end])
    y0 = initial_state(path=path, geometry=geometry, q0=q0, qd0=qd0, P_hat0=P_hat0)

    def rhs(t, y):
        return closed_loop_rhs(t, y, P=P, gains=gains, path=path, geometry=geometry)

    sol = solve_ivp(rhs, (0.0, t_end), y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
    if sol.status != 0:
        raise RuntimeError(f"reference_ge: solve_ivp failed at t = {sol.t[-1]}: {sol.message}")
    return _tabulate(sol.t, sol.y.T, P, gains, path, geometry)


def _tabulate(times, states, P, gains, path, geometry) -> np.ndarray:
    out = np.zeros(len(times), dtype=[(f, float) for f in FIELDS])
    for k, t in enumerate(times):
        y = states[k]
        des, ctl, qdd, lam = _evaluate(t, y, P, gains, path, geometry)
        q, qd = y[0:2], y[2:4]
        x = object_from_arm(q, geometry)
        xd, xdd = object_rates(q, qd, qdd, geometry)
        xc, yc = tip_position(q, geometry)
        xco, yco = tip_in_object(q, x, geometry)
        phi, dphi, ddphi = constraint_residuals(q, qd, qdd, x, xd, xdd, geometry)
        res = dynamics_residual(q, qd, qdd, lam, ctl.tau, P, geometry)
        row = out[k]
        vals = dict(
            time=t, theta1=q[0], theta2=q[1], dtheta1=qd[0], dtheta2=qd[1],
            ddtheta1=qdd[0], ddtheta2=qdd[1], x=x, dx=xd, ddx=xdd, xc=xc, yc=yc,
            xco=xco, yco=yco, theta1_d=des.q[0], theta2_d=des.q[1], dtheta1_d=des.qd[0],
            dtheta2_d=des.qd[1], x_d=des.x, xco_d=des.tip_obj, e1=ctl.e[0], e2=ctl.e[1],
            r1=ctl.r[0], r2=ctl.r[1], z=y[11], tau1=ctl.tau[0], tau2=ctl.tau[1],
            f2=ctl.tau[2], V=lyapunov(q, ctl.r, P, y[4:11], gains, geometry), D=y[12],
            phi=phi, dphi=dphi, ddphi=ddphi, dyn_residual=float(np.max(np.abs(res))))
        vals["lambda"] = lam
        vals["lambda_d"] = des.lambda_d
        vals["e_lambda"] = des.lambda_d - lam
        for i in range(7):
            vals[f"p_hat{i + 1}"] = y[4 + i]
        for f, v in vals.items():
            row[f] = v
    return out


def sampled_reference_ge(*, step: float, t_end: float = GE_T_END, n_substeps: int = 1,
                         output_every: int = 1, parameter_set: str = "paper",
                         P_true: Sequence[float] | None = None,
                         inertia: CoopInertia = CoopInertia(),
                         geometry: CoopGeometry = CoopGeometry(), path: CoopPath = CoopPath(),
                         gains: CoopGains = PAPER_GAINS, P_hat0: Sequence[float] = PAPER_P_HAT0,
                         q0: Sequence[float] | None = None, qd0: Sequence[float] | None = None,
                         ) -> np.ndarray:
    """The sampled-data closed loop a co-simulation with communication step ``step`` computes.

    At ``t_k = k * step``: the desired trajectory at ``t_k``; the control (34) from the plant
    state at ``t_k``; the plant's ``lambda_k`` under that control (direct feedthrough).  Over
    ``[t_k, t_k+1]``: the plant advances by ``n_substeps`` RK4 steps with the control held
    (zero-order hold); ``P_hat`` and ``z`` advance by explicit Euler with the inputs held.
    Global error vs :func:`reference_ge` is O(step) (ZOH and Euler).

    Parameters
    ----------
    step : float
        Communication step (s); ``t_end / step`` must be an integer (within 1e-9).
    output_every : int
        Keep every ``output_every``-th communication point (``t_end`` is always kept if
        it is a multiple).
    (others as :func:`reference_ge`)

    Returns
    -------
    ndarray
        Structured array with the fields :data:`FIELDS` (``D`` accumulates
        ``r^T K r`` by the left-point rule).
    """
    P = np.asarray(P_true, dtype=float) if P_true is not None else plant_P(
        parameter_set=parameter_set, inertia=inertia, geometry=geometry)
    check_P(P, geometry)
    check_gains(gains)
    n = int(round(t_end / step))
    if abs(n * step - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"sampled_reference_ge: t_end = {t_end} s is not a multiple of "
                         f"step = {step} s")
    y = initial_state(path=path, geometry=geometry, q0=q0, qd0=qd0, P_hat0=P_hat0)
    h_sub = step / n_substeps
    times, states = [], []
    for k in range(n + 1):
        t = k * step
        des, ctl, _, lam = _evaluate(t, y, P, gains, path, geometry)
        if k % output_every == 0:
            times.append(t)
            states.append(y.copy())
        if k == n:
            break
        x = tuple(y[0:4])
        for _ in range(n_substeps):
            x = plant_rk4_step(x, h_sub, ctl.tau, P, geometry)
        y_next = y.copy()
        y_next[0:4] = x
        y_next[4:11] = y[4:11] + step * adaptation_rate(ctl.Psi_r, ctl.L, ctl.r, gains)
        y_next[11] = y[11] + step * (des.lambda_d - lam)
        y_next[12] = y[12] + step * (gains.K[0] * ctl.r[0] ** 2 + gains.K[1] * ctl.r[1] ** 2)
        y = y_next
    return _tabulate(np.array(times), np.array(states), P, gains, path, geometry)
