"""Kinematics, constraint, dynamics and regressor of Ge, Huang & Lee (2000), section 4.

Tolerances: identities evaluated in double precision on O(1) quantities hold to a few
ulp, so they are checked at 1e-12 (absolute, on quantities of size <= ~10); checks
against central finite differences with step h have truncation O(h^2) and rounding
O(eps/h) errors, and use the tolerance given next to each.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from armcosim.models import coop
from armcosim.models.coop import (CoopGeometry, CoopInertia, CoopParameterError,
                                  InconsistentStateError)

pytestmark = pytest.mark.unit

GEOM = CoopGeometry()
P_SETS = {"paper": coop.paper_P(), "physical": coop.physical_P()}


def random_states(n: int, seed: int = 0):
    """Random joint states in the working range of section 4 (theta2 away from 0)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.array([rng.uniform(0.5, 2.0), rng.uniform(0.2, 2.5)])
        yield q, rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)


# ------------------------------------------------------------------ parameters P
def test_physical_P_from_section4_data():
    # hand-computed from m1 = m2 = 0.1, I1 = I2 = 0.3, l = 0.15, d = 0.3, M2 = 0.2, g = 9.8;
    # 1e-15: these are exact decimal sums, only rounding can differ
    expected = [0.6135, 0.0045, 0.30225, 0.441, 0.147, 0.06, 0.06]
    np.testing.assert_allclose(coop.physical_P(), expected, rtol=0, atol=1e-15)


def test_paper_P_differs_from_physics_only_in_p2():
    paper, phys = coop.paper_P(), coop.physical_P()
    rel = np.abs(paper - phys) / phys
    # the printed values are the physical ones rounded to 1-2 digits (<= 2.3 % off) ...
    assert np.all(np.delete(rel, 1) < 0.025), rel
    # ... except p2 = m2 d1 l2 = 0.0045, printed 0.04 (a factor 8.9)
    assert paper[1] / phys[1] == pytest.approx(0.04 / 0.0045, rel=1e-12)


def test_plant_P_choices_and_errors():
    np.testing.assert_array_equal(coop.plant_P(parameter_set="paper"), coop.paper_P())
    np.testing.assert_array_equal(coop.plant_P(parameter_set="physical"), coop.physical_P())
    with pytest.raises(CoopParameterError, match="'paper' or 'physical'"):
        coop.plant_P(parameter_set="papr")
    for P in P_SETS.values():
        coop.check_P(P, GEOM)
    bad = coop.paper_P()
    bad[6] = 0.07
    with pytest.raises(CoopParameterError, match="two object masses"):
        coop.check_P(bad, GEOM)
    with pytest.raises(ValueError, match="positive definite"):
        coop.check_P([0.3, 0.1, 0.3, 0.4, 0.1, 0.06, 0.06], GEOM)


# ------------------------------------------------------------------ kinematics
@pytest.mark.parametrize("seed", range(3))
def test_property1_LT_JT_nc_is_zero(seed):
    """Property 1 (27): L^T J^1T n_c = 0, with J and L built independently."""
    for q, *_ in random_states(50, seed):
        v = coop.L_matrix(q, GEOM).T @ coop.jacobian(q, GEOM).T @ coop.contact_normal()
        assert np.max(np.abs(v)) < 1e-15  # exact cancellation up to one rounding


def test_L_is_gradient_of_109_and_Ldot_its_rate():
    # central differences, h = 1e-6: truncation ~h^2 = 1e-12, rounding ~1e-16/1e-6 = 1e-10
    h = 1e-6
    for q, qd, *_ in random_states(20):
        L = coop.L_matrix(q, GEOM)
        for i in range(2):
            dq = np.zeros(2)
            dq[i] = h
            fd = (coop.object_from_arm(q + dq, GEOM) - coop.object_from_arm(q - dq, GEOM)) / (2 * h)
            assert abs(fd - L[2, i]) < 1e-8
        fd_Ld = (coop.L_matrix(q + h * qd, GEOM) - coop.L_matrix(q - h * qd, GEOM)) / (2 * h)
        np.testing.assert_allclose(coop.L_dot(q, qd, GEOM), fd_Ld, rtol=0, atol=1e-8)


def test_kinematics_consistency_98_to_101_and_109():
    for q, *_ in random_states(20):
        x = coop.object_from_arm(q, GEOM)
        # (109) puts the tip on the line (101); 1e-15: one subtraction of O(1) numbers
        assert abs(coop.constraint(q, x, GEOM)) < 1e-15
        xc, yc = coop.tip_position(q, GEOM)
        xco, yco = coop.tip_in_object(q, x, GEOM)
        assert (xco, yco) == pytest.approx((xc - x, yc - GEOM.b), abs=1e-15)
    # J1 = d(tip)/dq, central differences (tolerance as above)
    h = 1e-6
    for q, *_ in random_states(10, seed=5):
        J1 = coop.arm_jacobian(q, GEOM)
        for i in range(2):
            dq = np.zeros(2)
            dq[i] = h
            fd = (np.array(coop.tip_position(q + dq, GEOM))
                  - np.array(coop.tip_position(q - dq, GEOM))) / (2 * h)
            np.testing.assert_allclose(J1[:, i], fd, rtol=0, atol=1e-8)


def test_reduced_model_properties_2_and_3():
    """M_L symmetric positive definite; M_L' - 2 C_L skew-symmetric (Christoffel C1)."""
    h = 1e-6
    for name, P in P_SETS.items():
        for q, qd, *_ in random_states(20):
            red = coop.reduced_model(q, qd, P, GEOM)
            assert np.max(np.abs(red.ML - red.ML.T)) < 1e-15   # L^T M L: symmetric to rounding
            assert np.all(np.linalg.eigvalsh(red.ML) > 0), name
            MLp = coop.reduced_model(q + h * qd, qd, P, GEOM).ML
            MLm = coop.reduced_model(q - h * qd, qd, P, GEOM).ML
            N = (MLp - MLm) / (2 * h) - 2 * red.CL
            # FD tolerance 1e-8 as above (entries of M_L are O(1))
            np.testing.assert_allclose(N + N.T, 0.0, atol=1e-8)


# ------------------------------------------------------------------ regressor W P
@pytest.mark.parametrize("name", P_SETS)
def test_regressor_identity_reduced_model(name):
    """Property 4 (28): Psi(q, q', v, a) P = M^1 a + C^1(q, q') v + G^1 for random states."""
    P = P_SETS[name]
    for q, qd, v, a in random_states(100, seed=1):
        red = coop.reduced_model(q, qd, P, GEOM)
        lhs = coop.regressor(q, qd, v, a) @ P
        rhs = red.M1 @ a + red.C1 @ v + red.G1
        np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12)


def test_regressor_identity_against_textbook_arm_from_masses():
    """Psi P_phys equals the two-link arm written from m, I, l, d directly (not from P)."""
    m1, m2, I1, I2, l1, l2, M2, g = CoopInertia()
    d1 = GEOM.d1
    P = coop.physical_P()
    for q, qd, v, a in random_states(50, seed=2):
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        M11 = I1 + m1 * l1 ** 2 + I2 + m2 * (d1 ** 2 + l2 ** 2 + 2 * d1 * l2 * c2)
        M12 = I2 + m2 * (l2 ** 2 + d1 * l2 * c2)
        M22 = I2 + m2 * l2 ** 2
        h = m2 * d1 * l2 * s2
        C = np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])
        G = np.array([(m1 * l1 + m2 * d1) * g * math.cos(q[0]) + m2 * l2 * g * math.cos(q.sum()),
                      m2 * l2 * g * math.cos(q.sum())])
        arm = np.array([[M11, M12], [M12, M22]]) @ a + C @ v + G
        L, Ld = coop.L_matrix(q, GEOM), coop.L_dot(q, qd, GEOM)
        obj = M2 * (L[2] @ a + Ld[2] @ v)
        np.testing.assert_allclose(coop.regressor(q, qd, v, a) @ P, [*arm, obj],
                                   rtol=0, atol=1e-12)


# ------------------------------------------------------------------ constrained dynamics
@pytest.mark.parametrize("name", P_SETS)
def test_constrained_solve_satisfies_16_and_constraint(name):
    P = P_SETS[name]
    rng = np.random.default_rng(3)
    for q, qd, *_ in random_states(100, seed=3):
        tau = rng.normal(scale=3.0, size=3)
        a1, a2, lam = coop.constrained_dynamics(q, qd, tau, P, GEOM)
        # unreduced equations (16): residual of N m-sized terms, 1e-12 = a few ulp of ~10
        res = coop.dynamics_residual(q, qd, (a1, a2), lam, tau, P, GEOM)
        assert np.max(np.abs(res)) < 1e-12
        x = coop.object_from_arm(q, GEOM)
        xd, xdd = coop.object_rates(q, qd, (a1, a2), GEOM)
        phi, phid, phidd = coop.constraint_residuals(q, qd, (a1, a2), x, xd, xdd, GEOM)
        assert max(abs(phi), abs(phid), abs(phidd)) < 1e-12


def test_constraint_acceleration_by_finite_differences():
    """Phi(t) along the second-order Taylor path of the solved motion has Phi'' = 0.

    Independent of the analytic curvature term: Phi is evaluated from (98)-(101) only.
    Second central difference, h = 1e-3: truncation ~h^2 * Phi'''' ~ 1e-6 * O(10), rounding
    ~ 1e-16 / h^2 = 1e-10; tolerance 1e-4 m/s^2 against accelerations of O(10).
    """
    P = coop.paper_P()
    rng = np.random.default_rng(4)
    h = 1e-3
    for q, qd, *_ in random_states(20, seed=4):
        tau = rng.normal(scale=3.0, size=3)
        a1, a2, _ = coop.constrained_dynamics(q, qd, tau, P, GEOM)
        qdd = np.array([a1, a2])
        x = coop.object_from_arm(q, GEOM)
        xd, xdd = coop.object_rates(q, qd, qdd, GEOM)

        def phi(t, dxdd=0.0):
            return coop.constraint(q + qd * t + 0.5 * qdd * t * t,
                                   x + xd * t + 0.5 * (xdd + dxdd) * t * t, GEOM)

        fd2 = (phi(h) - 2 * phi(0.0) + phi(-h)) / h ** 2
        assert abs(fd2) < 1e-4
        # the check has teeth: an object acceleration 1e-2 m/s^2 off shows as Phi'' = -1e-2
        bad = (phi(h, 1e-2) - 2 * phi(0.0, 1e-2) + phi(-h, 1e-2)) / h ** 2
        assert bad == pytest.approx(-1e-2, abs=1e-4)


@pytest.mark.parametrize("name", P_SETS)
def test_lambda_matches_full_coordinate_kkt_solve(name):
    """lambda and accelerations from the 3-equation reduced solve equal the 4x4
    Lagrange-multiplier (KKT) solve in full coordinates q = (theta1, theta2, x).
    Both are direct solves of well-conditioned systems: 1e-11 relative."""
    P = P_SETS[name]
    rng = np.random.default_rng(5)
    for q, qd, *_ in random_states(100, seed=5):
        tau = rng.normal(scale=3.0, size=3)
        a1, a2, lam = coop.constrained_dynamics(q, qd, tau, P, GEOM)
        x = coop.object_from_arm(q, GEOM)
        xd, xdd = coop.object_rates(q, qd, (a1, a2), GEOM)
        qdd_full, lam_full = coop.constrained_dynamics_full([*q, x], [*qd, xd], tau, P, GEOM)
        assert lam == pytest.approx(lam_full, rel=1e-11, abs=1e-11)
        np.testing.assert_allclose(qdd_full, [a1, a2, xdd], rtol=1e-11, atol=1e-11)


def test_energy_balance_of_the_constrained_plant():
    """E(T) - E(0) = int tau . q' dt: the contact force does no work (property 1).

    Plant alone under smooth open-loop torques for 2 s, rtol 1e-11: the balance error is
    integration error, ~1e-10 J against an energy change of O(1) J; tolerance 1e-8 J.
    """
    P = coop.physical_P()

    def tau(t):
        return np.array([0.8 * math.sin(2 * t) + 0.7, 0.3 * math.cos(3 * t), 0.5 * math.sin(t)])

    def rhs(t, y):
        q, qd = y[:2], y[2:4]
        u = tau(t)
        a1, a2, _ = coop.constrained_dynamics(q, qd, u, P, GEOM)
        xd = coop.object_rates(q, qd, (a1, a2), GEOM)[0]
        return [qd[0], qd[1], a1, a2, u[0] * qd[0] + u[1] * qd[1] + u[2] * xd]

    q0, qd0 = np.array([1.2, 0.9]), np.array([0.3, -0.2])
    sol = solve_ivp(rhs, (0, 2.0), [*q0, *qd0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13)
    y = sol.y[:, -1]
    dE = coop.mechanical_energy(y[:2], y[2:4], P, GEOM) - coop.mechanical_energy(q0, qd0, P, GEOM)
    assert abs(dE) > 0.05  # the test means something: the energy does change
    assert abs(dE - y[4]) < 1e-8


def test_baumgarte_full_coordinates_keeps_constraint():
    """The full-coordinate KKT route with Baumgarte gains pulls an initial violation back
    (Phi'' + 2 alpha Phi' + beta^2 Phi = 0): 1 mm off, alpha = beta = 20 1/s, after 1 s
    the violation is < 1e-6 m (analytic: (1 + 20 t) e^(-20 t) * 1e-3 ~ 4e-11)."""
    P = coop.paper_P()
    q0 = np.array([1.2, 0.9])
    x0 = coop.object_from_arm(q0, GEOM) + 1e-3

    def rhs(t, y):
        qdd, _ = coop.constrained_dynamics_full(y[:3], y[3:], [0.5, 0.1, 0.0], P, GEOM,
                                                alpha=20.0, beta=20.0)
        return [*y[3:], *qdd]

    sol = solve_ivp(rhs, (0, 1.0), [*q0, x0, 0, 0, 0], rtol=1e-10, atol=1e-12)
    assert abs(coop.constraint(sol.y[:2, -1], sol.y[2, -1], GEOM)) < 1e-6


def test_inconsistent_initial_state_is_rejected_with_reason():
    q = (1.2, 0.9)
    x = coop.object_from_arm(q, GEOM)
    xd = coop.L_matrix(q, GEOM)[2] @ np.array([0.1, 0.2])
    coop.check_consistent_state(q, (0.1, 0.2), x, xd, GEOM)
    with pytest.raises(InconsistentStateError, match=r"requires x = ") as info:
        coop.check_consistent_state(q, (0.1, 0.2), x + 0.01, xd, GEOM)
    assert isinstance(info.value, ValueError)
    with pytest.raises(InconsistentStateError, match=r"requires x' = "):
        coop.check_consistent_state(q, (0.1, 0.2), x, xd + 0.1, GEOM)
