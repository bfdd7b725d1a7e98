"""Error dynamics (15) and the nlsys computed-torque loop linearised along the case-1 ellipse."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from armcosim.papers.fotouhi1999.analysis.linearize import (EllipseParameters, error_dynamics, linear_error_response,
                                         linearize_along)
from armcosim.models import gains as model_gains, tlrm

pytestmark = pytest.mark.unit

TIMES = [0.0, math.pi / 2, math.pi, 3 * math.pi / 2, 2 * math.pi, 3.0]
PSI = 30.0 / 226.0


def test_error_dynamics_case1():
    rep = error_dynamics(225.0, 30.0)
    # kv^2 = 4 kp: four eigenvalues at -15 (double per joint; numerically split by ~sqrt(eps)*15)
    np.testing.assert_allclose(rep.eigenvalues.real, -15.0, atol=1e-6)
    np.testing.assert_allclose(rep.eigenvalues.imag, 0.0, atol=1e-6)
    np.testing.assert_allclose(rep.natural_frequency, 15.0, rtol=1e-7)
    np.testing.assert_allclose(rep.damping, 1.0, rtol=1e-7)
    # critically damped free response e(t) = (1 + w t) e^{-w t}: 2 % when (1 + x) e^{-x} = 0.02
    x = brentq(lambda x: (1 + x) * math.exp(-x) - 0.02, 1.0, 20.0, xtol=1e-15)
    for ts in rep.settling_time:
        assert ts == pytest.approx(x / 15.0, rel=1e-9)     # both found by brentq to ~1e-14 s


def test_linear_response_matches_closed_form():
    t = np.linspace(0.0, 1.0, 201)
    x = linear_error_response(225.0, 30.0, t, [1e-4, 0.0, 0.0, 2e-4])
    w = 15.0
    e1 = 1e-4 * (1 + w * t) * np.exp(-w * t)
    e2 = 2e-4 * t * np.exp(-w * t)
    # solve_ivp with rtol 1e-10, atol 1e-14 on values ~1e-4: abs error << 1e-12
    np.testing.assert_allclose(x[:, 0], e1, atol=1e-12)
    np.testing.assert_allclose(x[:, 2], e2, atol=1e-12)


def test_exact_parameters_linearise_to_the_ideal_decoupled_A():
    pts = linearize_along(TIMES)
    A_ideal, _, _ = model_gains.error_system((225.0, 225.0), (30.0, 30.0), (PSI, PSI))
    for p in pts:
        np.testing.assert_array_equal(p.a_ideal, A_ideal)
        # With exact estimates the loop is affine in the state (the computed torque cancels the
        # dynamics), so control.linearize's forward differences (eps = 1e-6) carry no truncation
        # error, only roundoff ~ |tau| * 1e-16 / 1e-6 * |M^-1| ~ 1e-8; bound 1e-6 (A entries ~ 225)
        assert p.max_abs_difference <= 1e-6, p.t
        assert p.coupling <= 1e-6
        # e = 0 is an equilibrium of the error: no forcing, up to roundoff of M^-1 (M a + Q - Q)
        assert np.max(np.abs(p.forcing)) <= 1e-12


def test_case1_initial_estimates_couple_and_slow_the_loop():
    arm = tlrm.ArmParameters()
    hat = arm.replace(m_a=3.0, m_b=1.5)
    pts = linearize_along(TIMES, theta_hat=hat.linear_values())
    traj = EllipseParameters()
    for p in pts:
        # drift at e = 0 is eq. (15)'s forcing B M^-1 W(phi'') Phi, an identity of the linear-in-parameters
        # model (eq. 12): equal to roundoff, values ~ 2.5 rad/s^2 -> 1e-10
        np.testing.assert_allclose(p.forcing, p.forcing_expected, atol=1e-10)
        assert np.max(np.abs(p.forcing)) > 1.0
        # with m1 = m2 = I1 = I2 = 0, M^ = 3/4 M and Q^ = 3/4 Q exactly, so with a = phi_d'' + Kv e' + Kp e
        #   phi'' = M^-1 (3/4 (M a + Q) - Q) = 3/4 a - 1/4 M^-1 Q,
        # and since x = -(q - q_d), d(e'')/dx = d(phi'')/dq = 3/4 (ideal feedback rows) - 1/4 d(M^-1 Q)/dq,
        # the last term differenced centrally here
        phid, dphid, ddphid = traj.at(p.t)
        x0 = np.concatenate([phid, dphid])

        def minv_q(q):
            M, Q = tlrm.inertia_and_bias(q[:2], q[2:], arm)
            return np.linalg.solve(M, Q)

        J = np.zeros((2, 4))
        h = 1e-5
        for k in range(4):
            dq = np.zeros(4)
            dq[k] = h
            J[:, k] = (minv_q(x0 + dq) - minv_q(x0 - dq)) / (2 * h)
        order = [0, 2, 1, 3]
        A_ideal = p.a_ideal
        expected = A_ideal.copy()
        expected[[1, 3], :] = 0.75 * A_ideal[[1, 3], :] - 0.25 * J[:, order]
        # forward differences in control.linearize (eps 1e-6) on a smooth map with second
        # derivatives ~ g/l * masses ~ 50: truncation <= 2.5e-5 (observed 1.2e-6); central differences ~ 1e-9
        np.testing.assert_allclose(p.a, expected, atol=1e-4)
        # the loop stays stable but the eigenvalues move from -15 (double) towards
        # 3/4-scaled gains: w_n^2 = 168.75, zeta = sqrt(3/4): -11.25 +- 6.50j, plus the coupling
        assert np.all(p.eigenvalues.real < 0)
        assert p.max_abs_difference > 50.0        # kp (1 - 3/4) = 56.25 in A[1, 0]
        assert p.coupling > 0.5
