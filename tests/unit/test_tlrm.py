"""TLRM dynamics (Fotouhi eq. 1-2, Appendix 2) against independent computations.

Oracles: the Lagrangian of point masses and rigid links assembled from finite-difference
Jacobians of the forward kinematics (independent of Appendix 2), the power balance
dE/dt = τ·φ̇ − friction losses, and the paper's own W of eq. (35).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from armcosim.models import tlrm

pytestmark = pytest.mark.unit

ARM = tlrm.ArmParameters(l1=0.9, l2=0.7, lc1=0.4, lc2=0.3, m1=1.3, m2=0.8, I1=0.11, I2=0.07,
                         m_a=4.0, m_b=2.0, g=9.81)


def _points(phi, arm):
    """(mass, position) of the four masses and the two link angles, for the Lagrangian."""
    a, b = phi
    c1 = np.array([np.cos(a), np.sin(a)])
    c12 = np.array([np.cos(a + b), np.sin(a + b)])
    elbow = arm.l1 * c1
    return [(arm.m1, arm.lc1 * c1), (arm.m_a, elbow), (arm.m2, elbow + arm.lc2 * c12),
            (arm.m_b, elbow + arm.l2 * c12)]


def _lagrangian_mass_matrix(phi, arm, h=1e-30):
    """Σ m JᵀJ + link inertias, with the Jacobians by complex-step differentiation (exact)."""
    M = np.zeros((2, 2))
    jac = []
    for i in range(2):
        dp = np.zeros(2, dtype=complex); dp[i] = 1j * h
        jac.append([p[1].imag / h for p in _points(phi + dp, arm)])
    for k, (m, _) in enumerate(_points(phi, arm)):
        J = np.column_stack([jac[0][k], jac[1][k]])
        M += m * J.T @ J
    # link rotations: omega1 = dphi1, omega2 = dphi1 + dphi2
    M += arm.I1 * np.array([[1, 0], [0, 0]]) + arm.I2 * np.array([[1, 1], [1, 1]])
    return M


def _potential(phi, arm):
    return arm.g * sum(m * p[1] for m, p in _points(phi, arm))


@pytest.mark.parametrize("seed", range(5))
def test_mass_matrix_matches_lagrangian_of_the_masses(seed):
    # complex-step Jacobians are exact to rounding: 1e-12
    rng = np.random.default_rng(seed)
    phi = rng.uniform(-3, 3, 2)
    M, _ = tlrm.inertia_and_bias(phi, np.zeros(2), ARM.replace(g=0.0))
    assert np.allclose(M, _lagrangian_mass_matrix(phi, ARM), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_bias_matches_coriolis_and_gravity_from_the_lagrangian(seed):
    # Q = Ṁ φ̇ − ½ ∂(φ̇ᵀ M φ̇)/∂φ + ∂V/∂φ by central differences of the complex-step M
    # (h = 1e-5: truncation ~1e-10, rounding ~1e-11) → assert 1e-7
    rng = np.random.default_rng(100 + seed)
    phi, dphi = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
    h = 1e-5
    Mfun = lambda q: _lagrangian_mass_matrix(q, ARM)
    Mdot = (Mfun(phi + h * dphi) - Mfun(phi - h * dphi)) / (2 * h)
    grad_T = np.zeros(2)
    grad_V = np.zeros(2)
    for i in range(2):
        dp = np.zeros(2); dp[i] = h
        grad_T[i] = (dphi @ Mfun(phi + dp) @ dphi - dphi @ Mfun(phi - dp) @ dphi) / (4 * h)
        grad_V[i] = (_potential(phi + dp, ARM) - _potential(phi - dp, ARM)) / (2 * h)
    expected = Mdot @ dphi - grad_T + grad_V
    _, Q = tlrm.inertia_and_bias(phi, dphi, ARM)
    assert np.allclose(Q, expected, rtol=1e-7, atol=1e-7)


def test_energy_is_conserved_without_input_and_power_balance_with_input():
    # RK4 at h = 1e-3 over 2 s: global error O(h^4) ~1e-10 relative; assert 1e-8.
    p = tlrm.base_parameters(ARM)
    fr = (0.0, 0.0, 0.0, 0.0)
    x = (0.3, -0.4, 1.0, -0.5)
    e0 = tlrm.energy(*x, p, ARM.g)
    for _ in range(2000):
        x = tlrm.rk4_step(x, 1e-3, 0.0, 0.0, p, ARM.g, fr)
    assert abs(tlrm.energy(*x, p, ARM.g) - e0) <= 1e-8 * abs(e0)

    # with a constant torque and viscous friction: E(T) − E(0) = ∫ (τ·φ̇ − fv φ̇²) dt,
    # integrated as one augmented ODE by solve_ivp (rtol 1e-11): agreement 1e-8 J
    arm = ARM.replace(fv1=0.3, fv2=0.2)
    p = tlrm.base_parameters(arm)
    tau = (3.0, -1.0)

    def rhs(t, y):
        dd = tlrm.forward_dynamics(y[0], y[1], y[2], y[3], tau[0], tau[1], p, arm.g,
                                   tlrm.friction_of(arm))
        power = tau[0] * y[2] + tau[1] * y[3] - arm.fv1 * y[2] ** 2 - arm.fv2 * y[3] ** 2
        return [y[2], y[3], dd[0], dd[1], power]

    y0 = [0.3, -0.4, 1.0, -0.5, 0.0]
    sol = solve_ivp(rhs, (0, 2), y0, rtol=1e-11, atol=1e-12, method="DOP853")
    yT = sol.y[:, -1]
    dE = tlrm.energy(*yT[:4], p, arm.g) - tlrm.energy(*y0[:4], p, arm.g)
    assert dE == pytest.approx(yT[4], abs=1e-8)


@pytest.mark.parametrize("seed", range(8))
def test_regressor_identity_for_all_linear_parameters(seed):
    # W θ = M φ̈ + Q exactly (same floating-point terms in another order): 1e-11 relative
    rng = np.random.default_rng(seed)
    arm = ARM.replace(fv1=0.4, fv2=0.1, fc1=0.2, fc2=0.3)
    phi, dphi, dd = rng.normal(size=2) * 2, rng.normal(size=2), rng.normal(size=2) * 3
    M, Q = tlrm.inertia_and_bias(phi, dphi, arm)
    W = tlrm.regressor_matrix(phi, dphi, dd, arm, tlrm.LINEAR_PARAMETERS)
    lhs = M @ dd + Q
    assert np.allclose(W @ np.array(arm.linear_values()), lhs, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("seed", range(8))
def test_regressor_gives_model_error_for_wrong_estimates(seed):
    # eq. (12): W (P − P̂) = ΔM φ̈ + ΔQ, for any estimate P̂ of the linear parameters
    rng = np.random.default_rng(50 + seed)
    phi, dphi, dd = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
    true = ARM.replace(fv1=0.2, fc2=0.1)
    est = true.replace(m_a=true.m_a + rng.normal(), m_b=true.m_b + rng.normal(),
                       m1=abs(true.m1 + rng.normal()), I2=0.5, fv1=0.0, fc2=0.4)
    M, Q = tlrm.inertia_and_bias(phi, dphi, true)
    Mh, Qh = tlrm.inertia_and_bias(phi, dphi, est)
    W = tlrm.regressor_matrix(phi, dphi, dd, true, tlrm.LINEAR_PARAMETERS)
    phi_err = np.array(true.linear_values()) - np.array(est.linear_values())
    assert np.allclose(W @ phi_err, (M - Mh) @ dd + (Q - Qh), rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("seed", range(5))
def test_regressor_for_m_a_m_b_is_eq_35_of_the_paper(seed):
    # the paper's w11, w12, w22 (Appendix 2) typed in independently; exact up to rounding
    rng = np.random.default_rng(seed)
    (p1, p2), (d1, d2), (a1, a2) = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
    l1, l2, g = ARM.l1, ARM.l2, ARM.g
    w11 = l1 ** 2 * a1 + l1 * math.cos(p1) * g
    w12 = ((l1 ** 2 + l2 ** 2 + 2 * l1 * l2 * math.cos(p2)) * a1 + (l2 ** 2 + l1 * l2 * math.cos(p2)) * a2
           - l1 * l2 * math.sin(p2) * (2 * d1 + d2) * d2 + (l1 * math.cos(p1) + l2 * math.cos(p1 + p2)) * g)
    w22 = ((l2 ** 2 + l1 * l2 * math.cos(p2)) * a1 + l2 ** 2 * a2 + l1 * l2 * math.sin(p2) * d1 ** 2
           + l2 * math.cos(p1 + p2) * g)
    W = tlrm.regressor_matrix(np.array([p1, p2]), np.array([d1, d2]), np.array([a1, a2]), ARM)
    assert np.allclose(W, [[w11, w12], [0.0, w22]], rtol=1e-12, atol=1e-12)


def test_singular_inertia_is_reported():
    massless = tlrm.ArmParameters(m_a=0.0, m_b=0.0)
    with pytest.raises(tlrm.ModelDomainError, match="singular"):
        tlrm.forward_dynamics(0.1, 0.2, 0, 0, 1.0, 1.0, tlrm.base_parameters(massless), 9.81)
