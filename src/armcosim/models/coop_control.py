"""Model-based adaptive motion/force controller of Ge, Huang & Lee (2000), section 3.1.

Control law (34), with the misprints corrected (see docs/paper-notes.md (Ge 2000))::

    tau = Psi_r P_hat - J^1T n_c (lambda_d + k_lambda z) + L^{+T} K r^1
    z'  = e_lambda = lambda_d - lambda                          (force-error integral)
    P_hat' = Gamma Psi_r^T L r^1                                (42), for P_hat

with ``e^1 = q_d^1 - q^1`` (29), ``r^1 = e^1' + K_e e^1`` (31),
``q_r^1' = q_d^1' + K_e e^1`` (32), ``q_r^1'' = q_d^1'' + K_e e^1'``,
``Psi_r = Psi(q^1, q^1', q_r^1', q_r^1'')`` and ``L^{+T} = L (L^T L)^-1`` standing for
the ``L^{-T}`` of (34) (``L`` is 3x2; any ``u`` with ``L^T u = K r`` serves the proof,
this is the minimum-norm one and has no component along ``J^1T n_c``).

Lyapunov function (43): ``V = 1/2 r^T M_L r + 1/2 P_tilde^T Gamma^-1 P_tilde`` with
``P_tilde = P - P_hat``; along the continuous closed loop ``V' = -r^T K r`` (47).

Gains of section 4.1: ``K_e = diag(20, 20)``, ``K = diag(15, 15)``, ``k_lambda = 15``,
``Gamma = 15 I_7`` (:data:`PAPER_GAINS`).  Diagonal gains are given as their diagonals.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .coop import CoopGeometry, CoopModelError, ell, regressor

__all__ = ["CoopGains", "PAPER_GAINS", "CoopControl", "adaptive_control",
           "adaptation_rate", "lyapunov", "check_gains", "check_gain_entries", "tracking_errors"]

Vec = Sequence[float] | np.ndarray


class CoopGains(NamedTuple):
    """Controller gains of section 4.1 (diagonals of the diagonal matrices).

    Attributes
    ----------
    Ke : (float, float)
        ``K_e`` (1/s), (31)-(32).
    K : (float, float)
        ``K`` (N m s/rad), (34).
    k_lambda : float
        Force-integral gain ``k_lambda`` (1/s), (34).
    Gamma : tuple of 7 floats
        Adaptation gains, (42) (units of p_i^2 per (N m s) ...).
    """

    Ke: tuple[float, float] = (20.0, 20.0)
    K: tuple[float, float] = (15.0, 15.0)
    k_lambda: float = 15.0
    Gamma: tuple[float, ...] = (15.0,) * 7


#: Gains of section 4.1.
PAPER_GAINS = CoopGains()


def check_gains(gains: CoopGains) -> None:
    """Reject non-positive or wrongly sized gains (all must be > 0, finite).

    Raises
    ------
    CoopModelError
        Listing every bad entry.
    """
    check_gain_entries(gains, (("Ke", 2, False), ("K", 2, False), ("Gamma", 7, False)), ("k_lambda",),
                       what="controller gains")


def check_gain_entries(gains: NamedTuple, vectors: Sequence[tuple[str, int, bool]], scalars: Sequence[str], *,
                       what: str) -> None:
    """Reject gains whose diagonals have the wrong size or an entry not finite and > 0.

    Parameters
    ----------
    gains : NamedTuple
        The gains (attributes named in ``vectors`` and ``scalars``).
    vectors : sequence of (str, int, bool)
        ``(name, size, zero allowed)`` of each diagonal.
    scalars : sequence of str
        Scalar gains (finite, > 0).
    what : str
        For the message: ``"invalid {what}: ..."``.

    Raises
    ------
    CoopModelError
        Listing every bad entry.
    """
    problems = []
    for name, n, allow0 in vectors:
        v = getattr(gains, name)
        if len(v) != n:
            problems.append(f"{name}: expected {n} diagonal entries, got {len(v)}")
        elif not all(math.isfinite(x) and (x >= 0 if allow0 else x > 0) for x in v):
            problems.append(f"{name}: expected entries {'>=' if allow0 else '>'} 0, got {list(v)}")
    for name in scalars:
        v = getattr(gains, name)
        if not (math.isfinite(v) and v > 0):
            problems.append(f"{name}: expected > 0, got {v!r}")
    if problems:
        raise CoopModelError(f"invalid {what}: " + "; ".join(problems))


def tracking_errors(th1: float, th2: float, w1: float, w2: float, q1_d: Vec, qd1_d: Vec, qdd1_d: Vec,
                    Ke: Sequence[float]) -> tuple[float, ...]:
    """Errors and reference motion of section 3, shared by the laws (34) and (81).

    Returns ``(e1, e2, ed1, ed2, v1, v2, a1, a2, r1, r2)``: ``e^1 = q_d^1 - q^1`` (29) (rad),
    its rate (rad/s), ``q_r^1' = q_d^1' + K_e e^1`` (32) (rad/s), ``q_r^1''`` (rad/s^2) and
    ``r^1 = e^1' + K_e e^1`` (31) (rad/s).
    """
    ke1, ke2 = Ke
    e1, e2 = q1_d[0] - th1, q1_d[1] - th2
    ed1, ed2 = qd1_d[0] - w1, qd1_d[1] - w2
    v1, v2 = qd1_d[0] + ke1 * e1, qd1_d[1] + ke2 * e2          # q_r'  (32)
    a1, a2 = qdd1_d[0] + ke1 * ed1, qdd1_d[1] + ke2 * ed2      # q_r''
    r1, r2 = ed1 + ke1 * e1, ed2 + ke2 * e2                    # r     (31)
    return e1, e2, ed1, ed2, v1, v2, a1, a2, r1, r2


class CoopControl(NamedTuple):
    """Everything the controller computes at one instant.

    Attributes
    ----------
    tau : ndarray (3,)
        ``(tau11, tau12, tau2)``: arm torques (N m) and manipulator-2 force (N), (34).
    e : ndarray (2,)
        ``e^1`` (rad), (29).
    ed : ndarray (2,)
        ``e^1'`` (rad/s).
    r : ndarray (2,)
        ``r^1`` (rad/s), (31).
    qdr, qddr : ndarray (2,)
        ``q_r^1'`` (rad/s) (32) and ``q_r^1''`` (rad/s^2).
    Psi_r : ndarray (3, 7)
        Regressor at ``(q^1, q^1', q_r^1', q_r^1'')``.
    L : ndarray (3, 2)
    j : ndarray (3,)
        ``J^1T n_c``.
    lambda_cmd : float
        ``lambda_d + k_lambda z`` (N), the force the law asks for.
    """

    tau: np.ndarray
    e: np.ndarray
    ed: np.ndarray
    r: np.ndarray
    qdr: np.ndarray
    qddr: np.ndarray
    Psi_r: np.ndarray
    L: np.ndarray
    j: np.ndarray
    lambda_cmd: float


def adaptive_control(q1: Vec, qd1: Vec, q1_d: Vec, qd1_d: Vec, qdd1_d: Vec, P_hat: Vec,
                     z: float, *, lambda_d: float, gains: CoopGains = PAPER_GAINS,
                     geometry: CoopGeometry = CoopGeometry()) -> CoopControl:
    """Control law (34) with ``L^{-T}`` read as ``L (L^T L)^-1``.

    Parameters
    ----------
    q1, qd1 : measured ``q^1`` (rad), ``q^1'`` (rad/s)
    q1_d, qd1_d, qdd1_d : desired ``q_d^1`` (rad), ``q_d^1'`` (rad/s), ``q_d^1''`` (rad/s^2)
    P_hat : parameter estimates (7,)
    z : float
        Integral of the force error ``int_0^t e_lambda`` (N s).
    lambda_d : float
        Desired contact force (N).
    gains : CoopGains
    geometry : CoopGeometry

    Returns
    -------
    CoopControl
    """
    th1, th2 = q1
    w1, w2 = qd1
    k1, k2 = gains.K
    e1, e2, ed1, ed2, v1, v2, a1, a2, r1, r2 = tracking_errors(th1, th2, w1, w2, q1_d, qd1_d, qdd1_d, gains.Ke)
    Psi = regressor(q1, qd1, (v1, v2), (a1, a2))
    l1, l2, *_ = ell(th1, th2, geometry.d1, geometry.d2)
    # L (L^T L)^-1 K r : L^T L = I + l l^T, its inverse = I - l l^T / (1 + |l|^2)
    kr1, kr2 = k1 * r1, k2 * r2
    sc = (l1 * kr1 + l2 * kr2) / (1.0 + l1 * l1 + l2 * l2)
    y1, y2 = kr1 - l1 * sc, kr2 - l2 * sc
    u = np.array([y1, y2, l1 * y1 + l2 * y2])
    inv_s2 = 1.0 / math.sqrt(2.0)
    j = np.array([l1 * inv_s2, l2 * inv_s2, -inv_s2])
    lam_cmd = lambda_d + gains.k_lambda * z
    tau = Psi @ np.asarray(P_hat, dtype=float) - j * lam_cmd + u
    L = np.array([[1.0, 0.0], [0.0, 1.0], [l1, l2]])
    return CoopControl(tau, np.array([e1, e2]), np.array([ed1, ed2]), np.array([r1, r2]),
                       np.array([v1, v2]), np.array([a1, a2]), Psi, L, j, lam_cmd)


def adaptation_rate(Psi_r: np.ndarray, L: np.ndarray, r: Vec,
                    gains: CoopGains = PAPER_GAINS) -> np.ndarray:
    """Parameter-estimate rate ``P_hat' = Gamma Psi_r^T L r^1``, eq. (42) corrected.

    The paper prints ``P_tilde' = Gamma Psi_r^T L r^1``; with ``P_tilde = P - P_hat``
    the law that makes (46) give (47) is this one for ``P_hat`` (equivalently
    ``P_tilde' = -Gamma Psi_r^T L r^1``).

    Returns
    -------
    ndarray (7,)
        Units of ``p_i`` per second.
    """
    return np.asarray(gains.Gamma, dtype=float) * (Psi_r.T @ (L @ np.asarray(r, dtype=float)))


def lyapunov(q1: Vec, r: Vec, P_true: Vec, P_hat: Vec, gains: CoopGains = PAPER_GAINS,
             geometry: CoopGeometry = CoopGeometry()) -> float:
    """Lyapunov function (43), ``V = 1/2 r^T M_L(q^1) r + 1/2 P_tilde^T Gamma^-1 P_tilde`` (J).

    ``M_L = L^T M L`` uses the true parameters ``P_true`` (property 2).
    """
    th1, th2 = q1
    p1, p2, p3 = P_true[0], P_true[1], P_true[2]
    m2o = P_true[5] / geometry.d1
    c2 = math.cos(th2)
    l1, l2, *_ = ell(th1, th2, geometry.d1, geometry.d2)
    a11 = p1 + 2.0 * p2 * c2 + m2o * l1 * l1
    a12 = p3 + p2 * c2 + m2o * l1 * l2
    a22 = p3 + m2o * l2 * l2
    r1, r2 = r
    kin = 0.5 * (a11 * r1 * r1 + 2.0 * a12 * r1 * r2 + a22 * r2 * r2)
    Pt = np.asarray(P_true, dtype=float) - np.asarray(P_hat, dtype=float)
    return float(kin + 0.5 * np.sum(Pt * Pt / np.asarray(gains.Gamma, dtype=float)))
