"""Two-link rigid manipulator (TLRM) of Fotouhi et al. 1999, eq. (1)-(2) and Appendix 2.

Joint angles ``phi1`` (shoulder, from the y axis) and ``phi2`` (elbow, relative to link 1),
in rad; task space (y, z) with gravity along -z. Point masses ``m_a`` at the elbow and
``m_b`` at the tip; links of mass ``m1``, ``m2`` with centres of mass at ``lc1``, ``lc2``
and central inertias ``I1``, ``I2``. Optional viscous (``fv``, N.m.s/rad) and Coulomb
(``fc``, N.m) friction per joint enter Q as ``fv*dphi + fc*sign(dphi)``.

Everything here works on Python floats with :mod:`math` (these functions run every
integrator stage inside the FMUs); :func:`regressor_matrix` and friends return numpy arrays
for analysis and tests.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ._errors import ModelDomainError

#: Parameters that enter eq. (1) linearly once the geometry (l1, l2, lc1, lc2) is known,
#: in the canonical order used by the controller FMU's ``p_hat[k]`` slots.
LINEAR_PARAMETERS = ("m_a", "m_b", "m1", "m2", "I1", "I2", "fv1", "fv2", "fc1", "fc2")
#: SI units of :data:`LINEAR_PARAMETERS`.
LINEAR_UNITS = ("kg", "kg", "kg", "kg", "kg.m2", "kg.m2", "N.m.s/rad", "N.m.s/rad", "N.m", "N.m")


class ArmParameters(NamedTuple):
    """Physical parameters of the TLRM (SI units). Defaults: Fotouhi eq. (37)."""

    l1: float = 1.0      #: shoulder link length (m)
    l2: float = 1.0      #: elbow link length (m)
    lc1: float = 0.5     #: shoulder link centre of mass from its joint (m)
    lc2: float = 0.5     #: elbow link centre of mass from its joint (m)
    m1: float = 0.0      #: shoulder link mass (kg)
    m2: float = 0.0      #: elbow link mass (kg)
    I1: float = 0.0      #: shoulder link inertia about its centre of mass (kg.m2)
    I2: float = 0.0      #: elbow link inertia about its centre of mass (kg.m2)
    m_a: float = 4.0     #: point mass at the elbow (kg)
    m_b: float = 2.0     #: point mass (payload) at the tip (kg)
    g: float = 9.81      #: gravitational acceleration (m/s2)
    fv1: float = 0.0     #: viscous friction, joint 1 (N.m.s/rad)
    fv2: float = 0.0     #: viscous friction, joint 2 (N.m.s/rad)
    fc1: float = 0.0     #: Coulomb friction, joint 1 (N.m)
    fc2: float = 0.0     #: Coulomb friction, joint 2 (N.m)

    def replace(self, **changes: float) -> "ArmParameters":
        """Copy with some fields changed (unknown names raise ``TypeError``)."""
        return self._replace(**changes)

    def linear_values(self) -> tuple:
        """Values of :data:`LINEAR_PARAMETERS`, in that order."""
        return tuple(getattr(self, n) for n in LINEAR_PARAMETERS)


def base_parameters(a: ArmParameters) -> tuple:
    """The eleven lumped parameters p1..p11 of Appendix 2 (index 0 is p1).

    p1 = m1 lc1², p2 = I1, p3 = m2 lc2², p4 = I2, p5 = (m2+m_a+m_b) l1², p6 = m_b l2²,
    p7 = m1 lc1, p8 = (m2+m_a+m_b) l1, p9 = m2 lc2, p10 = m_b l2, p11 = (m2 lc2 + m_b l2) l1.
    Units: kg.m2 for p1..p6 and p11, kg.m for p7..p10.
    """
    l1, l2, lc1, lc2 = a.l1, a.l2, a.lc1, a.lc2
    m_out = a.m2 + a.m_a + a.m_b
    return (a.m1 * lc1 * lc1, a.I1, a.m2 * lc2 * lc2, a.I2, m_out * l1 * l1,
            a.m_b * l2 * l2, a.m1 * lc1, m_out * l1, a.m2 * lc2, a.m_b * l2,
            (a.m2 * lc2 + a.m_b * l2) * l1)


def sign(x: float) -> float:
    """-1.0, 0.0 or 1.0: the sign of ``x`` (0.0 for ±0 and nan)."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def mass_and_bias(phi1: float, phi2: float, dphi1: float, dphi2: float, p: tuple,
                  g: float, friction: tuple = (0.0, 0.0, 0.0, 0.0)) -> tuple:
    """Inertia matrix M and vector Q of eq. (1)-(2), from the lumped parameters ``p``.

    Returns ``(m11, m12, m22, q1, q2)`` with M in kg.m2 and Q in N.m.
    ``friction`` is ``(fv1, fv2, fc1, fc2)``.
    """
    c2 = math.cos(phi2)
    s2 = math.sin(phi2)
    c1 = math.cos(phi1)
    c12 = math.cos(phi1 + phi2)
    p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11 = p
    a22 = p3 + p4 + p6
    a12 = a22 + p11 * c2
    a11 = p1 + p2 + p5 + a22 + 2.0 * p11 * c2
    a13 = p11 * s2
    a24 = (p9 + p10) * c12
    a14 = (p7 + p8) * c1 + a24
    fv1, fv2, fc1, fc2 = friction
    # sign() a call, not inline, so vectorised.py runs this very code with numpy's sign
    # (measured: 3.5 % of this function, 0.02 us per call)
    q1 = -a13 * (2.0 * dphi1 + dphi2) * dphi2 + a14 * g + fv1 * dphi1 + fc1 * sign(dphi1)
    q2 = a13 * dphi1 * dphi1 + a24 * g + fv2 * dphi2 + fc2 * sign(dphi2)
    return a11, a12, a22, q1, q2


def solve2(m11: float, m12: float, m22: float, b1: float, b2: float) -> tuple:
    """Solve the symmetric 2x2 system M x = b; raise ModelDomainError if M is singular."""
    det = m11 * m22 - m12 * m12
    mm = m11 * m22
    if not det > 1e-14 * (mm if mm > 1.0 else 1.0):        # max(1, m11 m22) without the call
        raise ModelDomainError(f"inertia matrix is singular or indefinite (det = {det:.3g})")
    return (m22 * b1 - m12 * b2) / det, (m11 * b2 - m12 * b1) / det


def forward_dynamics(phi1: float, phi2: float, dphi1: float, dphi2: float,
                     tau1: float, tau2: float, p: tuple, g: float,
                     friction: tuple = (0.0, 0.0, 0.0, 0.0)) -> tuple:
    """Joint accelerations (rad/s2) from eq. (1): M φ̈ = τ − Q."""
    m11, m12, m22, q1, q2 = mass_and_bias(phi1, phi2, dphi1, dphi2, p, g, friction)
    return solve2(m11, m12, m22, tau1 - q1, tau2 - q2)


def state_derivative(x: tuple, tau1: float, tau2: float, p: tuple, g: float,
                     friction: tuple) -> tuple:
    """d/dt of the state ``x = (phi1, phi2, dphi1, dphi2)`` under a held torque."""
    dd1, dd2 = forward_dynamics(x[0], x[1], x[2], x[3], tau1, tau2, p, g, friction)
    return (x[2], x[3], dd1, dd2)


def rk4_step(x: tuple, h: float, tau1: float, tau2: float, p: tuple, g: float,
             friction: tuple, k1: tuple | None = None) -> tuple:
    """One classical Runge-Kutta step of length h (s) with the torque held constant.

    Stages k1..k4 of :func:`state_derivative`, written out on scalars (this runs at every
    communication step of the plant FMU; the unrolled form does the same floating-point
    operations in the same order as ``x + 0.5*h*k`` over tuples, at about half the cost).
    ``k1``: the accelerations ``forward_dynamics(*x, tau1, tau2, p, g, friction)`` when the
    caller has them already (the plant FMU's feedthrough output at the start of the step):
    the same numbers, one evaluation fewer.
    """
    fd = forward_dynamics
    x1, x2, x3, x4 = x
    hh = 0.5 * h
    if k1 is None:
        a3, a4 = fd(x1, x2, x3, x4, tau1, tau2, p, g, friction)        # k1 = (x3, x4, a3, a4)
    else:
        a3, a4 = k1
    y1, y2, y3, y4 = x1 + hh * x3, x2 + hh * x4, x3 + hh * a3, x4 + hh * a4
    b3, b4 = fd(y1, y2, y3, y4, tau1, tau2, p, g, friction)            # k2 = (y3, y4, b3, b4)
    z1, z2, z3, z4 = x1 + hh * y3, x2 + hh * y4, x3 + hh * b3, x4 + hh * b4
    c3, c4 = fd(z1, z2, z3, z4, tau1, tau2, p, g, friction)            # k3 = (z3, z4, c3, c4)
    w1, w2, w3, w4 = x1 + h * z3, x2 + h * z4, x3 + h * c3, x4 + h * c4
    d3, d4 = fd(w1, w2, w3, w4, tau1, tau2, p, g, friction)            # k4 = (w3, w4, d3, d4)
    h6 = h / 6.0
    return (x1 + h6 * (x3 + 2.0 * y3 + 2.0 * z3 + w3),
            x2 + h6 * (x4 + 2.0 * y4 + 2.0 * z4 + w4),
            x3 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
            x4 + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4))


def energy(phi1: float, phi2: float, dphi1: float, dphi2: float, p: tuple, g: float) -> float:
    """Kinetic plus potential energy (J), potential zero at z = 0 (z up, gravity along -z)."""
    m11, m12, m22, _, _ = mass_and_bias(phi1, phi2, 0.0, 0.0, p, 0.0)
    return energy_with_inertia(m11, m12, m22, phi1, phi2, dphi1, dphi2, p, g)


def energy_with_inertia(m11: float, m12: float, m22: float, phi1: float, phi2: float,
                        dphi1: float, dphi2: float, p: tuple, g: float) -> float:
    """:func:`energy` with the inertia matrix M(φ2) already known (the first three values of
    :func:`mass_and_bias` at this state: they depend on φ2 and ``p`` only)."""
    kinetic = 0.5 * (m11 * dphi1 * dphi1 + 2.0 * m12 * dphi1 * dphi2 + m22 * dphi2 * dphi2)
    potential = g * ((p[6] + p[7]) * math.sin(phi1) + (p[8] + p[9]) * math.sin(phi1 + phi2))
    return kinetic + potential


def base_regressor(phi1: float, phi2: float, dphi1: float, dphi2: float,
                   dd1: float, dd2: float, g: float) -> tuple:
    """Rows of Y with M(p) φ̈ + Q(p) = Y p for the lumped p1..p11 (no friction).

    Returns two 11-tuples (row for τ1, row for τ2).
    """
    c2 = math.cos(phi2)
    s2 = math.sin(phi2)
    gc1 = g * math.cos(phi1)
    gc12 = g * math.cos(phi1 + phi2)
    s = dd1 + dd2
    y11 = (2.0 * dd1 + dd2) * c2 - s2 * (2.0 * dphi1 + dphi2) * dphi2
    row1 = (dd1, dd1, s, s, dd1, s, gc1, gc1, gc12, gc12, y11)
    row2 = (0.0, 0.0, s, s, 0.0, s, 0.0, 0.0, gc12, gc12, c2 * dd1 + s2 * dphi1 * dphi1)
    return row1, row2


def linear_map(l1: float, l2: float, lc1: float, lc2: float) -> tuple:
    """∂p/∂θ for θ = (m_a, m_b, m1, m2, I1, I2): 11 rows of 6 (Appendix 2, known geometry)."""
    rows = [[0.0] * 6 for _ in range(11)]
    # p1 = m1 lc1^2
    rows[0][2] = lc1 * lc1
    rows[1][4] = 1.0                       # p2 = I1
    rows[2][3] = lc2 * lc2                 # p3 = m2 lc2^2
    rows[3][5] = 1.0                       # p4 = I2
    rows[4][0] = rows[4][1] = rows[4][3] = l1 * l1   # p5 = (m2+ma+mb) l1^2
    rows[5][1] = l2 * l2                   # p6 = mb l2^2
    rows[6][2] = lc1                       # p7 = m1 lc1
    rows[7][0] = rows[7][1] = rows[7][3] = l1        # p8 = (m2+ma+mb) l1
    rows[8][3] = lc2                       # p9 = m2 lc2
    rows[9][1] = l2                        # p10 = mb l2
    rows[10][1] = l2 * l1                  # p11 = (m2 lc2 + mb l2) l1
    rows[10][3] = lc2 * l1
    return tuple(tuple(r) for r in rows)


def regressor_rows(phi1: float, phi2: float, dphi1: float, dphi2: float,
                   dd1: float, dd2: float, l1: float, l2: float, lc1: float, lc2: float,
                   g: float) -> tuple:
    """Regressor W of eq. (42) for all ten :data:`LINEAR_PARAMETERS`.

    ``W θ = M φ̈ + Q`` with θ = (m_a, m_b, m1, m2, I1, I2, fv1, fv2, fc1, fc2): returns two
    10-tuples. Columns for m_a, m_b reduce to eq. (35) / Appendix 2.
    """
    c2 = math.cos(phi2)
    s2 = math.sin(phi2)
    gc1 = g * math.cos(phi1)
    gc12 = g * math.cos(phi1 + phi2)
    s = dd1 + dd2
    cor1 = (2.0 * dd1 + dd2) * c2 - s2 * (2.0 * dphi1 + dphi2) * dphi2   # coefficient of p11, row 1
    cor2 = c2 * dd1 + s2 * dphi1 * dphi1                                  # coefficient of p11, row 2
    # m_a: p5 (l1^2), p8 (l1)
    w1_ma = l1 * l1 * dd1 + l1 * gc1
    w2_ma = 0.0
    # m_b: p5 l1^2, p6 l2^2, p8 l1, p10 l2, p11 l1 l2
    w1_mb = l1 * l1 * dd1 + l2 * l2 * s + l1 * gc1 + l2 * gc12 + l1 * l2 * cor1
    w2_mb = l2 * l2 * s + l2 * gc12 + l1 * l2 * cor2
    # m1: p1 lc1^2, p7 lc1
    w1_m1 = lc1 * lc1 * dd1 + lc1 * gc1
    # m2: p3 lc2^2, p5 l1^2, p8 l1, p9 lc2, p11 lc2 l1
    w1_m2 = lc2 * lc2 * s + l1 * l1 * dd1 + l1 * gc1 + lc2 * gc12 + lc2 * l1 * cor1
    w2_m2 = lc2 * lc2 * s + lc2 * gc12 + lc2 * l1 * cor2
    sg1 = sign(dphi1)
    sg2 = sign(dphi2)
    row1 = (w1_ma, w1_mb, w1_m1, w1_m2, dd1, s, dphi1, 0.0, sg1, 0.0)
    row2 = (w2_ma, w2_mb, 0.0, w2_m2, 0.0, s, 0.0, dphi2, 0.0, sg2)
    return row1, row2


def regressor_matrix(phi: np.ndarray, dphi: np.ndarray, ddphi: np.ndarray,
                     arm: ArmParameters, names: tuple = ("m_a", "m_b")) -> np.ndarray:
    """Regressor W (2 x len(names)) of eq. (42) for a subset of :data:`LINEAR_PARAMETERS`."""
    idx = [_linear_index(n) for n in names]
    r1, r2 = regressor_rows(phi[0], phi[1], dphi[0], dphi[1], ddphi[0], ddphi[1],
                            arm.l1, arm.l2, arm.lc1, arm.lc2, arm.g)
    return np.array([[r1[i] for i in idx], [r2[i] for i in idx]])


def _linear_index(name: str) -> int:
    try:
        return LINEAR_PARAMETERS.index(name)
    except ValueError:
        raise ModelDomainError(
            f"{name!r} is not a linear parameter; expected one of {', '.join(LINEAR_PARAMETERS)}"
        ) from None


def friction_of(a: ArmParameters) -> tuple:
    """``(fv1, fv2, fc1, fc2)`` of an :class:`ArmParameters`."""
    return (a.fv1, a.fv2, a.fc1, a.fc2)


def inertia_and_bias(phi: np.ndarray, dphi: np.ndarray, arm: ArmParameters) -> tuple:
    """``(M, Q)`` as numpy arrays (2x2, 2) for analysis code."""
    m11, m12, m22, q1, q2 = mass_and_bias(phi[0], phi[1], dphi[0], dphi[1],
                                          base_parameters(arm), arm.g, friction_of(arm))
    return np.array([[m11, m12], [m12, m22]]), np.array([q1, q2])
