"""Independent oracles for the Fotouhi 1999 controller (models/adaptive.py, models/gains.py).

Nothing here takes its expectation from the functions under test:

- the arm is re-derived from its Lagrangian with sympy (point masses m_a, m_b, links with
  m1, m2, I1, I2, viscous and Coulomb friction), so the regressor W of eq. (42) is
  ∂τ/∂θ of that derivation, and M, Q of the true plant come from it too;
- the update law (31) is checked through the Lyapunov function of eq. (17): along the
  closed loop (plant from the Lagrangian, control law (5)-(6) and update law (31) from the
  model), dV/dt must equal the proof's expression (22), -xᵀRx + Φᵀ(Γ⁻¹)˙Φ, for random
  states; a sign error, a wrong column, Γ(t_{k+1}) for Γ(t_k) or a wrong M̂ breaks it;
- Ω and R (eqs. 23-26, 30) are solved here from the Lyapunov equation AᵀΩ + ΩA = -R with
  ΩB = Cᵀ and R diagonal, ψ of eq. (29) is checked by the property that defines it
  (r11 = r22) and the SPR property by evaluating G(jω) = C(jωI - A)⁻¹B numerically;
- resets against eqs. (32)-(33) on hand-built cases.
"""
import math

import numpy as np
import pytest

sp = pytest.importorskip("sympy", reason="missing the optional extra 'test' (pip install -e '.[test]'): "
                                         "sympy not installed")

from armcosim.models import adaptive, gains, tlrm

pytestmark = pytest.mark.unit
THETA_NAMES = tlrm.LINEAR_PARAMETERS          # m_a, m_b, m1, m2, I1, I2, fv1, fv2, fc1, fc2


def _lagrangian_arm():
    """τ(q, q̇, q̈; θ, geometry, g) of the two-link arm, from its Lagrangian.

    Angles: φ1 from the y axis, φ2 relative to link 1, gravity along -z (Fotouhi fig. 1).
    """
    q1, q2, dq1, dq2, dd1, dd2 = sp.symbols("q1 q2 dq1 dq2 dd1 dd2", real=True)
    l1, l2, lc1, lc2, g = sp.symbols("l1 l2 lc1 lc2 g", positive=True)
    th = sp.symbols(" ".join(THETA_NAMES), real=True)
    m_a, m_b, m1, m2, I1, I2, fv1, fv2, fc1, fc2 = th
    q, dq, dd = (q1, q2), (dq1, dq2), (dd1, dd2)

    def pos(r1, r2):            # point at r1 along link 1 plus r2 along link 2, (y, z)
        return (r1 * sp.cos(q1) + r2 * sp.cos(q1 + q2), r1 * sp.sin(q1) + r2 * sp.sin(q1 + q2))

    def vel(p):
        return [sum(sp.diff(c, q[i]) * dq[i] for i in range(2)) for c in p]

    bodies = ((m1, pos(lc1, 0)), (m_a, pos(l1, 0)), (m2, pos(l1, lc2)), (m_b, pos(l1, l2)))
    T = sum(m * (vel(p)[0] ** 2 + vel(p)[1] ** 2) / 2 for m, p in bodies)
    T += I1 * dq1 ** 2 / 2 + I2 * (dq1 + dq2) ** 2 / 2
    U = g * sum(m * p[1] for m, p in bodies)
    L = T - U
    tau = []
    for i in range(2):
        dLdv = sp.diff(L, dq[i])
        ddt = sum(sp.diff(dLdv, q[k]) * dq[k] + sp.diff(dLdv, dq[k]) * dd[k] for k in range(2))
        tau.append(sp.expand(ddt - sp.diff(L, q[i])))
    tau[0] += fv1 * dq1 + fc1 * sp.sign(dq1)
    tau[1] += fv2 * dq2 + fc2 * sp.sign(dq2)
    args = (q1, q2, dq1, dq2, dd1, dd2, l1, l2, lc1, lc2, g)
    W = [[sp.diff(tau[i], p) for p in th] for i in range(2)]
    # τ is linear in θ: W θ reproduces τ exactly (a check of the derivation itself)
    assert all(sp.expand(sum(W[i][k] * th[k] for k in range(10)) - tau[i]) == 0 for i in range(2))
    return (sp.lambdify(args + th, tau, "math"), sp.lambdify(args, W, "math"))


@pytest.fixture(scope="module")
def arm_sym():
    return _lagrangian_arm()


def _random_state(rng):
    return tuple(rng.uniform(-math.pi, math.pi, 2)) + tuple(rng.normal(size=2)) + tuple(rng.normal(size=2))


def test_regressor_rows_are_the_lagrangian_sensitivities(arm_sym):
    # W of eq. (42) = ∂τ/∂θ of the Lagrangian arm, all ten columns, random states and
    # geometries; both are sums of a few O(1) terms: agreement to 1e-12
    _, W_of = arm_sym
    rng = np.random.default_rng(11)
    for _ in range(200):
        s = _random_state(rng)
        geo = tuple(rng.uniform(0.2, 1.5, 4))
        g = rng.uniform(1.0, 10.0)
        rows = tlrm.regressor_rows(*s, *geo, g)
        np.testing.assert_allclose(np.array(rows), np.array(W_of(*s, *geo, g), dtype=float),
                                   rtol=0, atol=1e-12)


def test_model_mass_matrix_and_bias_are_the_lagrangian_ones(arm_sym):
    # M φ̈ + Q of eq. (2) with the lumped p1..p11 of Appendix 2 equals τ of the Lagrangian
    tau_of, _ = arm_sym
    rng = np.random.default_rng(12)
    for _ in range(100):
        s = _random_state(rng)
        a = tlrm.ArmParameters(l1=rng.uniform(0.5, 1.5), l2=rng.uniform(0.5, 1.5), lc1=0.4, lc2=0.3,
                               m1=rng.uniform(0, 2), m2=rng.uniform(0, 2), I1=0.05, I2=0.02,
                               m_a=rng.uniform(1, 5), m_b=rng.uniform(1, 3), fv1=0.3, fv2=0.2,
                               fc1=0.1, fc2=0.05)
        M, Q = tlrm.inertia_and_bias(np.array(s[:2]), np.array(s[2:4]), a)
        expected = tau_of(*s, a.l1, a.l2, a.lc1, a.lc2, a.g, *a.linear_values())
        np.testing.assert_allclose(M @ np.array(s[4:]) + Q, expected, rtol=0, atol=1e-11)


# ---------------------------------------------------------------- Ω, R, ψ: eqs. (19)-(30)
def _paper_abc(kp, kv, psi):
    """A, B, C of eqs. (15)-(16), typed from the paper."""
    A = np.array([[0, 1, 0, 0], [-kp[0], -kv[0], 0, 0], [0, 0, 0, 1], [0, 0, -kp[1], -kv[1]]], float)
    B = np.array([[0, 0], [1, 0], [0, 0], [0, 1]], float)
    C = np.array([[psi[0], 1, 0, 0], [0, 0, psi[1], 1]], float)
    return A, B, C


def _solve_omega(A, B, C):
    """Symmetric Ω with ΩB = Cᵀ (19) and AᵀΩ + ΩA diagonal (R diagonal, eq. 25).

    Ten unknowns (upper triangle), solved by least squares; returns (Ω, R, residual).
    """
    idx = [(i, j) for i in range(4) for j in range(i, 4)]
    rows, rhs = [], []

    def basis(k):
        E = np.zeros((4, 4))
        i, j = idx[k]
        E[i, j] = E[j, i] = 1.0
        return E
    Es = [basis(k) for k in range(10)]
    for r in range(4):                     # ΩB = Cᵀ
        for c in range(2):
            rows.append([(E @ B)[r, c] for E in Es])
            rhs.append(C.T[r, c])
    for i in range(4):                     # off-diagonal of AᵀΩ + ΩA vanish
        for j in range(i + 1, 4):
            rows.append([(A.T @ E + E @ A)[i, j] for E in Es])
            rhs.append(0.0)
    sol, res, rank, _ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    assert rank == 10                      # Ω is unique, as the paper says after eq. (30)
    Om = sum(s * E for s, E in zip(sol, Es))
    R = -(A.T @ Om + Om @ A)
    return Om, R, np.linalg.norm(np.array(rows) @ sol - rhs)


GAIN_SETS = [((225.0, 225.0), (30.0, 30.0)), ((2000.0, 2500.0), (60.0, 90.0)), ((4.0, 9.0), (3.0, 5.0))]


@pytest.mark.parametrize("kp,kv", GAIN_SETS)
def test_omega_and_R_solve_the_lyapunov_equation(kp, kv):
    psi = tuple(gains.default_psi(kp[j], kv[j]) for j in (0, 1))
    A, B, C = _paper_abc(kp, kv, psi)
    Om, R, residual = _solve_omega(A, B, C)
    assert residual < 1e-9
    # the model's matrices are the ones solved here (1e-9 of the largest entry: a least-
    # squares solve with entries up to kp ~ 2500, measured 5e-12)
    np.testing.assert_allclose(gains.omega_matrix(kp, kv, psi), Om, rtol=0, atol=1e-9 * np.abs(Om).max())
    np.testing.assert_allclose(gains.r_matrix(kp, kv, psi), R, rtol=0, atol=1e-9 * np.abs(R).max())
    Am, Bm, Cm = gains.error_system(kp, kv, psi)
    assert np.array_equal(Am, A) and np.array_equal(Bm, B) and np.array_equal(Cm, C)
    # Ω and R positive definite (eqs. 27, 30)
    assert np.linalg.eigvalsh(Om).min() > 0 and np.linalg.eigvalsh(R).min() > 0
    # e_x = xᵀΩx of eq. (17)
    rng = np.random.default_rng(5)
    for _ in range(20):
        x = rng.normal(size=4)
        assert gains.tracking_norm((x[0], x[2]), (x[1], x[3]), kp, kv, psi) == pytest.approx(x @ Om @ x, rel=1e-12)


@pytest.mark.parametrize("kp,kv", GAIN_SETS)
def test_psi_of_eq_29_equalises_the_position_and_velocity_rates(kp, kv):
    # eq. (28): ψ is chosen so that r11 = r22 (and r33 = r44); check the property on the
    # solved R, and that any other ψ in (0, kv) breaks it
    for j in (0, 1):
        psi = [gains.default_psi(kp[i], kv[i]) for i in (0, 1)]
        _, R, _ = _solve_omega(*_paper_abc(kp, kv, psi))
        assert R[2 * j, 2 * j] == pytest.approx(R[2 * j + 1, 2 * j + 1], rel=1e-8)  # lstsq: measured 1e-10
        assert 0.0 < psi[j] < kv[j]                                  # eq. (27)
        psi[j] *= 1.1
        _, R, _ = _solve_omega(*_paper_abc(kp, kv, psi))
        assert abs(R[2 * j, 2 * j] - R[2 * j + 1, 2 * j + 1]) > 1e-3 * R[2 * j, 2 * j]


@pytest.mark.parametrize("kp,kv", GAIN_SETS)
def test_filtered_error_transfer_function_is_spr(kp, kv):
    # G(s) = C (sI - A)⁻¹ B, evaluated numerically, is diagonal with
    # G_jj = (s + ψ_j)/(s² + kv_j s + kp_j) and Re G(jω) > 0 for all ω (section 3.3)
    psi = tuple(gains.default_psi(kp[j], kv[j]) for j in (0, 1))
    A, B, C = gains.error_system(kp, kv, psi)
    for w in np.concatenate([[0.0], np.logspace(-3, 4, 200)]):
        s = 1j * w
        G = C @ np.linalg.solve(s * np.eye(4) - A, B)
        for j in (0, 1):
            assert G[j, j] == pytest.approx((s + psi[j]) / (s * s + kv[j] * s + kp[j]), rel=1e-9, abs=1e-300)
            assert G[j, j].real > 0
        assert abs(G[0, 1]) == 0 and abs(G[1, 0]) == 0
    # strictly proper with relative degree one and a zero at -ψ in the left half plane
    assert all(p > 0 for p in psi)


# ---------------------------------------------------------------- Lyapunov function (17), (22)
def _gamma_eq34(t, g0, r1, alpha):
    """Γ(t) and Γ̇(t) of eq. (34), typed from the paper (no saturation)."""
    return g0 + (1.0 - math.exp(-alpha * t)) * r1, alpha * math.exp(-alpha * t) * r1


@pytest.mark.parametrize("alpha", [0.0, 0.5])
@pytest.mark.parametrize("est", [(0, 1), (0, 1, 2, 3, 4, 5), tuple(range(10))])
def test_update_law_makes_dV_dt_the_proof_expression(arm_sym, est, alpha):
    """dV/dt = -xᵀRx + Φᵀ(Γ⁻¹)˙Φ (22) along the closed loop, for random states.

    V = xᵀΩx + ΦᵀΓ⁻¹Φ (17). ẋ comes from the Lagrangian plant driven by the model's
    control law (5)-(6); Φ̇ = -θ̂̇ from the model's update law (31) with the measured
    (true) acceleration. Both sides are O(1e3 .. 1e5); agreement to 1e-9 relative.
    """
    tau_of, _ = arm_sym
    rng = np.random.default_rng(7 + len(est))
    kp, kv = (225.0, 100.0), (30.0, 20.0)
    psi = (0.13, 0.2)                                   # any 0 < ψ < kv; not eq. (29)
    Om, R, _ = _solve_omega(*_paper_abc(kp, kv, psi))
    geo = (1.0, 0.8, 0.5, 0.35)
    g = 9.81
    for _ in range(30):
        truth = np.array([4.0, 2.0, 0.7, 0.4, 0.03, 0.02, 0.4, 0.3, 0.2, 0.1])
        theta_hat = truth.copy()
        theta_hat[list(est)] += rng.normal(scale=0.3, size=len(est))
        phi, dphi = rng.uniform(-1.5, 1.5, 2), rng.normal(size=2)
        phid, dphid, ddphid = phi + rng.normal(scale=0.05, size=2), dphi + rng.normal(scale=0.2, size=2), rng.normal(size=2)
        e, de = phid - phi, dphid - dphi
        tau1, tau2, m11, m12, m22 = adaptive.computed_torque(*phi, *dphi, *e, *de, *ddphid, kp, kv,
                                                             tuple(theta_hat), geo, g)
        # true plant: solve τ_Lagrange(φ̈) = τ for φ̈ (τ is affine in φ̈)
        f0 = np.array(tau_of(*phi, *dphi, 0.0, 0.0, *geo, g, *truth))
        Mt = np.column_stack([np.array(tau_of(*phi, *dphi, *u, *geo, g, *truth)) - f0
                              for u in ((1.0, 0.0), (0.0, 1.0))])
        dd = np.linalg.solve(Mt, np.array([tau1, tau2]) - f0)
        x = np.array([e[0], de[0], e[1], de[1]])
        xdot = np.array([de[0], ddphid[0] - dd[0], de[1], ddphid[1] - dd[1]])
        ef = (de[0] + psi[0] * e[0], de[1] + psi[1] * e[1])
        t = rng.uniform(0.0, 5.0)
        gam, dgam = zip(*(_gamma_eq34(t, 100.0 + 50 * k, 300.0, alpha) for k in range(len(est))))
        rates = adaptive.parameter_rate(*phi, *dphi, *dd, *ef, m11, m12, m22, gam, est, geo, g)
        Phi = truth[list(est)] - theta_hat[list(est)]
        Phidot = -np.array(rates)
        gam, dgam = np.array(gam), np.array(dgam)
        Vdot = 2 * x @ Om @ xdot + 2 * Phi @ (Phidot / gam) - Phi @ (dgam / gam ** 2 * Phi)
        proof = -x @ R @ x - Phi @ (dgam / gam ** 2 * Phi)
        scale = abs(x @ R @ x) + abs(2 * Phi @ (Phidot / gam)) + 1.0
        assert abs(Vdot - proof) < 1e-9 * scale, (Vdot, proof)
        # and the cancelled cross term is not trivially zero in these states
        assert abs(2 * Phi @ (Phidot / gam)) > 1e-3


def test_gamma_at_is_eq_34_with_saturation():
    rng = np.random.default_rng(9)
    for _ in range(50):
        t, g0, r1, alpha = rng.uniform(0, 20), rng.uniform(1, 500), rng.uniform(0, 500), rng.uniform(0, 2)
        expected = _gamma_eq34(t, g0, r1, alpha)[0]
        assert adaptive.gamma_at(t, g0, r1, alpha, 1e9) == pytest.approx(expected, rel=1e-14)
        cap = g0 + 0.5 * r1
        assert adaptive.gamma_at(t, g0, r1, alpha, cap) == pytest.approx(min(expected, cap), rel=1e-14)


# ---------------------------------------------------------------- resets (32)-(33)
@pytest.mark.parametrize("value,low,high,delta,expected", [
    (0.75, 1.0, 3.0, 0.25, (1.0, True)),       # p̂ = p_l - δ exactly: (32) uses ≤
    (0.7499, 1.0, 3.0, 0.25, (1.0, True)),
    (0.7501, 1.0, 3.0, 0.25, (0.7501, False)),  # inside the band below p_l: kept
    (1.0, 1.0, 3.0, 0.25, (1.0, False)),
    (3.2, 1.0, 3.0, 0.25, (3.2, False)),        # inside the band above p_h: kept
    (3.25, 1.0, 3.0, 0.25, (3.0, True)),        # p̂ = p_h + δ exactly: (33) uses ≥
    (1e6, 1.0, 3.0, 0.25, (3.0, True)),         # to p_h, not to p_h + δ
    (-1e6, 1.0, 3.0, 0.25, (1.0, True)),        # to p_l, not to p_l - δ
    (2.0, 2.0, 2.0, 0.0, (2.0, True)),          # δ = 0 and p_l = p_h: pinned
])
def test_reset_hand_built_cases(value, low, high, delta, expected):
    assert adaptive.reset(value, low, high, delta) == expected
