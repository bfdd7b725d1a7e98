"""Control law (34), adaptation law (42) and Lyapunov function (43) of Ge et al. (2000)."""
from __future__ import annotations

import numpy as np
import pytest

from armcosim.models import coop
from armcosim.models.coop import CoopGeometry
from armcosim.models.coop_control import (PAPER_GAINS, CoopGains, adaptation_rate,
                                          adaptive_control, check_gains, lyapunov)
from armcosim.models.coop_trajectory import CoopPath, desired_joint_trajectory
from armcosim.papers.ge2000.reference import closed_loop_rhs

pytestmark = pytest.mark.unit

GEOM = CoopGeometry()


def test_paper_gains():
    assert PAPER_GAINS.Ke == (20.0, 20.0) and PAPER_GAINS.K == (15.0, 15.0)
    assert PAPER_GAINS.k_lambda == 15.0 and PAPER_GAINS.Gamma == (15.0,) * 7
    check_gains(PAPER_GAINS)
    with pytest.raises(ValueError, match="Gamma: expected 7"):
        check_gains(CoopGains(Gamma=(1.0,) * 6))
    with pytest.raises(ValueError, match="k_lambda"):
        check_gains(CoopGains(k_lambda=0.0))


def test_pseudo_inverse_term_and_force_direction():
    """u = L (L^T L)^-1 K r satisfies L^T u = K r (what (39) needs) and j^T u = 0.

    Closed-form 2x2 inverse on O(1)-O(10) numbers: exact up to a few ulp, 1e-13."""
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(0.5, 2.0, size=2)
        qd = rng.normal(size=2)
        qdes, qddes = q + rng.normal(scale=0.01, size=2), rng.normal(size=2)
        P_hat = np.zeros(7)
        ctl = adaptive_control(q, qd, qdes, qddes, np.zeros(2), P_hat, 0.0, lambda_d=0.0,
                               geometry=GEOM)
        u = ctl.tau - ctl.Psi_r @ P_hat          # with P_hat = 0 and lambda_cmd = 0, tau = u
        np.testing.assert_allclose(ctl.L.T @ u, np.array(PAPER_GAINS.K) * ctl.r, atol=1e-13)
        assert abs(ctl.j @ u) < 1e-13
        np.testing.assert_allclose(ctl.j, coop.force_direction(q, GEOM), atol=1e-16)


@pytest.mark.parametrize("name", ["paper", "physical"])
def test_perfect_model_gives_exact_tracking_and_force(name):
    """With P_hat = P, z = 0 and the state on the desired trajectory, the plant's
    constrained solve returns q'' = q_d'' and lambda = lambda_d (to 1e-12)."""
    P = coop.plant_P(parameter_set=name)
    for t in np.linspace(0, 6, 13):
        d = desired_joint_trajectory(t, CoopPath(), GEOM)
        ctl = adaptive_control(d.q, d.qd, d.q, d.qd, d.qdd, P, 0.0, lambda_d=2.0, geometry=GEOM)
        a1, a2, lam = coop.constrained_dynamics(d.q, d.qd, ctl.tau, P, GEOM)
        np.testing.assert_allclose([a1, a2], d.qdd, atol=1e-12)
        assert lam == pytest.approx(2.0, abs=1e-12)


def test_lyapunov_rate_is_minus_rT_K_r():
    """dV/dt along the closed loop (central difference of V(t, y) along (t, y'),
    h = 1e-6: error ~1e-12 * V''' + 1e-16 / 1e-6) equals -r^T K r (47), to 1e-8 + 1e-6 |V'|."""
    P = coop.paper_P()
    rng = np.random.default_rng(1)
    path = CoopPath()

    def V_of(t, y):
        d = desired_joint_trajectory(t, path, GEOM)
        ctl = adaptive_control(y[:2], y[2:4], d.q, d.qd, d.qdd, y[4:11], y[11], lambda_d=2.0,
                               geometry=GEOM)
        return lyapunov(y[:2], ctl.r, P, y[4:11], PAPER_GAINS, GEOM), ctl.r

    for _ in range(10):
        t = rng.uniform(0, 6)
        d = desired_joint_trajectory(t, path, GEOM)
        y = np.concatenate([d.q + rng.normal(scale=0.05, size=2), d.qd + rng.normal(scale=0.3, size=2),
                            P + rng.normal(scale=0.1, size=7), [rng.normal()], [0.0]])
        dy = closed_loop_rhs(t, y, P=P)
        h = 1e-6
        Vdot = (V_of(t + h, y + h * dy)[0] - V_of(t - h, y - h * dy)[0]) / (2 * h)
        r = V_of(t, y)[1]
        expected = -(15.0 * r @ r)
        assert Vdot == pytest.approx(expected, abs=1e-8, rel=1e-6)
        assert dy[12] == pytest.approx(-expected, rel=1e-14)


def test_adaptation_rate_shape_and_sign():
    """P_hat' = Gamma Psi_r^T L r (42 corrected): zero when r = 0; scales with Gamma."""
    Psi = np.arange(21.0).reshape(3, 7)
    L = np.array([[1.0, 0.0], [0.0, 1.0], [0.3, -0.2]])
    assert np.all(adaptation_rate(Psi, L, [0.0, 0.0]) == 0.0)
    g = adaptation_rate(Psi, L, [1.0, 2.0], CoopGains(Gamma=(2.0,) * 7))
    np.testing.assert_allclose(g, 2.0 * Psi.T @ L @ [1.0, 2.0])
