"""Adaptive computed-torque controller of Fotouhi 1999, eqs. (3)-(6), (14), (17), (31)-(34).

The estimated vector θ̂ lives in the space of :data:`tlrm.LINEAR_PARAMETERS`
(m_a, m_b, m1, m2, I1, I2, fv1, fv2, fc1, fc2); the subset being estimated is given by a
tuple of indices ``est``. The remaining entries are the controller's known values.
"""
from __future__ import annotations

import math

from ._errors import ModelDomainError
from .tlrm import mass_and_bias, regressor_rows


def lumped_parameters(l1: float, l2: float, lc1: float, lc2: float, theta: tuple) -> tuple:
    """p1..p11 of Appendix 2 from θ = (m_a, m_b, m1, m2, I1, I2, ...) with known geometry."""
    m_a, m_b, m1, m2, I1, I2 = theta[0], theta[1], theta[2], theta[3], theta[4], theta[5]
    m_out = m2 + m_a + m_b
    return (m1 * lc1 * lc1, I1, m2 * lc2 * lc2, I2, m_out * l1 * l1, m_b * l2 * l2,
            m1 * lc1, m_out * l1, m2 * lc2, m_b * l2, (m2 * lc2 + m_b * l2) * l1)


def computed_torque(phi1: float, phi2: float, dphi1: float, dphi2: float,
                    e1: float, e2: float, de1: float, de2: float,
                    ddphi_d1: float, ddphi_d2: float, kp: tuple, kv: tuple,
                    theta: tuple, geometry: tuple, g: float) -> tuple:
    """Control law τ = M(φ, P̂) φ̈_e + Q(φ, φ̇, P̂), eqs. (5)-(6).

    ``geometry = (l1, l2, lc1, lc2)``. Returns ``(tau1, tau2, m11, m12, m22)`` with the
    estimated inertia matrix M̂ (kg.m2) needed by the update law.
    """
    p_hat = lumped_parameters(geometry[0], geometry[1], geometry[2], geometry[3], theta)
    m11, m12, m22, q1, q2 = mass_and_bias(phi1, phi2, dphi1, dphi2, p_hat, g,
                                          (theta[6], theta[7], theta[8], theta[9]))
    a1 = ddphi_d1 + kv[0] * de1 + kp[0] * e1
    a2 = ddphi_d2 + kv[1] * de2 + kp[1] * e2
    return m11 * a1 + m12 * a2 + q1, m12 * a1 + m22 * a2 + q2, m11, m12, m22


def gamma_at(t: float, gamma0: float, r1: float, alpha: float, gamma_max: float) -> float:
    """Adaptation gain γ(t) = min(γ0 + (1 − e^{−αt}) r1, γ_max), eq. (34) with saturation.

    With ``alpha = 0`` or ``r1 = 0`` the gain is the constant γ0 of eq. (31).
    """
    g = gamma0 + (1.0 - math.exp(-alpha * t)) * r1 if alpha != 0.0 else gamma0
    return g if g < gamma_max else gamma_max


def parameter_rate(phi1: float, phi2: float, dphi1: float, dphi2: float,
                   ddphi1: float, ddphi2: float, ef1: float, ef2: float,
                   m11: float, m12: float, m22: float, gammas: tuple, est: tuple,
                   geometry: tuple, g: float) -> tuple:
    """dθ̂/dt = Γ Wᵀ M̂⁻¹ e_f, eq. (31), for the estimated entries ``est`` (rates, in order).

    W is the regressor of eq. (42) evaluated at the *measured* acceleration φ̈.
    """
    det = m11 * m22 - m12 * m12
    if not det > 0.0:
        raise ModelDomainError(f"estimated inertia matrix M̂ is not positive definite (det = {det:.3g})")
    u1 = (m22 * ef1 - m12 * ef2) / det
    u2 = (m11 * ef2 - m12 * ef1) / det
    r1, r2 = regressor_rows(phi1, phi2, dphi1, dphi2, ddphi1, ddphi2,
                            geometry[0], geometry[1], geometry[2], geometry[3], g)
    return tuple(gammas[k] * (r1[i] * u1 + r2[i] * u2) for k, i in enumerate(est))


def reset(value: float, low: float, high: float, delta: float) -> tuple:
    """Parameter reset of eqs. (32)-(33): returns ``(new_value, was_reset)``."""
    if value <= low - delta:
        return low, True
    if value >= high + delta:
        return high, True
    return value, False


def estimation_norm(p_true: tuple, p_hat: tuple, gammas: tuple) -> float:
    """e_Φ = Φᵀ Γ⁻¹ Φ with Φ = P − P̂, eq. (17), over the estimated entries."""
    return sum((pt - ph) ** 2 / gm for pt, ph, gm in zip(p_true, p_hat, gammas))
