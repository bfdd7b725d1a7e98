"""Unit tests of ``armcosim.models.coop_rbf`` (Ge, Huang & Lee 2000, section 3.2).

Oracles: plain-Python loops written from the printed equations (70), (72)-(81), (86)-(88)
element by element; the plant model of ``coop`` (``L``, ``J^1T n_c``, ``reduced_model``);
and, in closed loop, a least-squares fit of the networks to the true ``M^1, C^1, G^1``
(with such weights and learning off the law (81) must reproduce the model-based ideal:
near-exact tracking with ``lambda = lambda_d``).  Vectorised and loop implementations do
the same arithmetic in a different order, so they agree to rounding (relative 1e-13).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from armcosim.models import coop, coop_control as cc, coop_rbf as cr
from armcosim.models.coop_trajectory import desired_joint_trajectory
from armcosim.papers.ge2000.reference_rbf import rbf_setup, run_summary, sampled_reference_ge_rbf

pytestmark = pytest.mark.unit

GEO = coop.CoopGeometry()


@pytest.fixture(scope="module")
def net():
    return cr.paper_networks()


def _random_state(rng):
    q = rng.uniform(0.3, 1.6, 2)
    return (q, rng.uniform(-1.2, 1.2, 2), q + rng.normal(scale=0.02, size=2),
            rng.uniform(-1.2, 1.2, 2), rng.normal(scale=3.0, size=2))


# ------------------------------------------------------------------------------ networks
def test_paper_grids_have_120_nodes_spanning_the_planned_ranges(net):
    assert net.q.size == 120 and net.z.size == 120
    assert cr.weight_count(net) == 15 * 120
    cq, cz = net.q.centres, net.z.centres
    assert cq.shape == (120, 2) and cz.shape == (120, 4)
    for c, lows, highs in ((cq, [-1.2] * 2, [1.7] * 2), (cz, [-1.2, -1.2, -1, -1], [1.7, 1.7, 1, 1])):
        np.testing.assert_array_equal(c.min(axis=0), lows)
        np.testing.assert_array_equal(c.max(axis=0), highs)
    # evenly spaced along every axis
    for nodes in net.q.nodes + net.z.nodes:
        assert np.allclose(np.diff(nodes), np.diff(nodes)[0], rtol=1e-12)
    assert [len(n) for n in net.q.nodes] == [10, 12] and [len(n) for n in net.z.nodes] == [5, 6, 2, 2]


@pytest.mark.parametrize("sigma2", [0.025, 2.5, 40.0])
def test_basis_is_eq_70_node_by_node(net, sigma2):
    rng = np.random.default_rng(1)
    grid = cr.paper_networks(sigma2=sigma2).z
    for _ in range(5):
        x = rng.uniform(-1.5, 2.0, 4)
        loop = [math.exp(-sum((x[d] - mu[d]) ** 2 for d in range(4)) / sigma2) for mu in grid.centres]
        # exp amplifies the rounding of its argument u: relative error ~ |u| eps, and
        # |u| = |x - mu|^2 / sigma^2 reaches ~1e3 for sigma^2 = 0.025
        rtol = 1e-15 * max(1.0, max(float(np.sum((x - mu) ** 2)) / sigma2 for mu in grid.centres))
        np.testing.assert_allclose(grid.basis(x), loop, rtol=rtol, atol=1e-300)
        np.testing.assert_allclose(cr.gaussian(x, grid.centres, sigma2), loop, rtol=rtol, atol=1e-300)


def test_invalid_networks_and_gains_are_rejected_with_every_problem():
    with pytest.raises(coop.CoopModelError) as ei:
        cr.paper_networks(sigma2=0.0, grid_q=(10, 0), q_range=(1.0, -1.0))
    msg = str(ei.value)
    assert "sigma2: expected a variance > 0, got 0.0" in msg
    assert "grid counts must be integers >= 1" in msg and "q_range: expected low < high" in msg
    with pytest.raises(coop.CoopModelError) as ei:
        cr.check_rbf_gains(cr.PAPER_RBF_GAINS._replace(Ks=(-1.0, 0.5), boundary=0.0, U=math.nan))
    msg = str(ei.value)
    assert "Ks: expected entries >= 0" in msg and "boundary: expected > 0" in msg and "U: expected > 0" in msg
    cr.check_rbf_gains(cr.PAPER_RBF_GAINS._replace(Ks=(0.0, 0.0)))   # K_s = 0 is allowed


# -------------------------------------------------------------------------- control law
def _loop_estimates(w, xi, zeta, lq, lz):
    """M_hat, C_hat, G_hat of (78)-(80) as explicit sums over the nodes (layout M, G, C)."""
    M = [[sum(w[(2 * k + j) * lq + i] * xi[i] for i in range(lq)) for j in range(2)] for k in range(3)]
    G = [sum(w[6 * lq + k * lq + i] * xi[i] for i in range(lq)) for k in range(3)]
    C = [[sum(w[9 * lq + (2 * k + j) * lz + i] * zeta[i] for i in range(lz)) for j in range(2)]
         for k in range(3)]
    return np.array(M), np.array(C), np.array(G)


def test_control_law_is_eq_81(net):
    """tau = M_hat q_r'' + C_hat q_r' + G_hat - J^1T n_c (lambda_d + k_lambda z)
    + L (L^T L)^-1 [K r + K_s sat(r / Delta)], assembled with coop's L and J^1T n_c."""
    rng = np.random.default_rng(2)
    lq, lz = net.sizes
    gains = cr.PAPER_RBF_GAINS._replace(Ks=(0.7, 0.3), K=(15.0, 12.0), Ke=(20.0, 18.0))
    for trial in range(6):
        q, qd, qdes, qddes, qdddes = _random_state(rng)
        if trial == 0:     # inside the boundary layer: r tiny
            qdes, qddes = q + 1e-5, qd - 2e-4
        w = rng.normal(scale=0.05, size=cr.weight_count(net))
        z = rng.normal()
        c = cr.rbf_control(q, qd, qdes, qddes, qdddes, w, z, lambda_d=2.0, net=net, gains=gains,
                           geometry=GEO)
        xi = [math.exp(-float(np.sum((q - mu) ** 2)) / net.q.sigma2) for mu in net.q.centres]
        zeta = [math.exp(-float(np.sum((np.r_[q, qd] - mu) ** 2)) / net.z.sigma2) for mu in net.z.centres]
        M, C, G = _loop_estimates(w, xi, zeta, lq, lz)
        np.testing.assert_allclose(c.M_hat, M, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(c.C_hat, C, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(c.G_hat, G, rtol=1e-12, atol=1e-15)
        e, ed = qdes - q, qddes - qd
        r = ed + np.array(gains.Ke) * e
        qdr, qddr = qddes + np.array(gains.Ke) * e, qdddes + np.array(gains.Ke) * ed
        sat = np.clip(r / gains.boundary, -1.0, 1.0)
        if trial == 0:
            assert np.all(np.abs(r) < gains.boundary)
        L, j = coop.L_matrix(q, GEO), coop.force_direction(q, GEO)
        y = np.array(gains.K) * r + np.array(gains.Ks) * sat
        u = L @ np.linalg.solve(L.T @ L, y)
        tau = M @ qddr + C @ qdr + G - j * (2.0 + gains.k_lambda * z) + u
        np.testing.assert_allclose(c.tau, tau, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(c.r, r, rtol=1e-13)
        np.testing.assert_allclose(c.Lr, L @ r, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(c.robust, np.array(gains.Ks) * sat, rtol=1e-13)
        # what (82) -> (83) uses: L^T u = K r + K_s sat(r), and u has no component along J^1T n_c
        np.testing.assert_allclose(L.T @ u, y, rtol=1e-12, atol=1e-14)
        assert abs(j @ u) < 1e-13 * max(1.0, np.abs(u).max())


def _loop_rates(c, gains, lq, lz):
    """(86)-(88) element by element: theta_kji' = Gamma xi_i q_r''_j (L r)_k, ..."""
    out = np.zeros(9 * lq + 6 * lz)
    for k in range(3):
        for j in range(2):
            for i in range(lq):
                out[(2 * k + j) * lq + i] = gains.Gamma * c.xi[i] * c.qddr[j] * c.Lr[k]
            for i in range(lz):
                out[9 * lq + (2 * k + j) * lz + i] = gains.Q * c.zeta[i] * c.qdr[j] * c.Lr[k]
        for i in range(lq):
            out[6 * lq + k * lq + i] = gains.U * c.xi[i] * c.Lr[k]
    return out


def test_vectorised_weight_update_equals_the_loop_on_random_data(net):
    rng = np.random.default_rng(3)
    lq, lz = net.sizes
    gains = cr.PAPER_RBF_GAINS._replace(Gamma=0.13, Q=0.27, U=4.1)
    for _ in range(5):
        q, qd, qdes, qddes, qdddes = _random_state(rng)
        w = rng.normal(scale=0.1, size=cr.weight_count(net))
        c = cr.rbf_control(q, qd, qdes, qddes, qdddes, w, 0.0, lambda_d=2.0, net=net, gains=gains)
        vec = cr.weight_rates(c, gains)
        loop = _loop_rates(c, gains, lq, lz)
        np.testing.assert_allclose(vec, loop, rtol=1e-13, atol=1e-300)
        # and the views of split_weights see the same blocks
        Th, A, B = cr.split_weights(vec, net)
        np.testing.assert_allclose(Th[2, 1], gains.Gamma * c.xi * c.qddr[1] * c.Lr[2], rtol=1e-13)
        np.testing.assert_allclose(A[0, 1], gains.Q * c.zeta * c.qdr[1] * c.Lr[0], rtol=1e-13)
        np.testing.assert_allclose(B[1], gains.U * c.xi * c.Lr[1], rtol=1e-13)


def test_update_satisfies_the_lyapunov_identities_92_to_94(net):
    """sum_k theta_tilde_k . theta_k'/Gamma = r^T L^T [Theta_tilde . Xi] q_r'' (92), likewise
    (93), (94): the rates are exactly what makes (91) collapse to (95)."""
    rng = np.random.default_rng(4)
    q, qd, qdes, qddes, qdddes = _random_state(rng)
    g = cr.PAPER_RBF_GAINS
    c = cr.rbf_control(q, qd, qdes, qddes, qdddes, np.zeros(cr.weight_count(net)), 0.0,
                       lambda_d=2.0, net=net, gains=g)
    rates = cr.weight_rates(c, g)
    wt = rng.normal(size=cr.weight_count(net))          # arbitrary weight error
    Tt, At, Bt = cr.split_weights(wt, net)
    Tr, Ar, Br = cr.split_weights(rates, net)
    Mt, Ct, Gt = Tt @ c.xi, At @ c.zeta, Bt @ c.xi
    rLT = c.Lr                                           # (L r)^T = r^T L^T
    assert np.sum(Tt * Tr) / g.Gamma == pytest.approx(rLT @ Mt @ c.qddr, rel=1e-12)
    assert np.sum(At * Ar) / g.Q == pytest.approx(rLT @ Ct @ c.qdr, rel=1e-12)
    assert np.sum(Bt * Br) / g.U == pytest.approx(rLT @ Gt, rel=1e-12)


def test_monitoring_norms_and_tracking_energy(net):
    """The scalar true M^1, C^1, G^1 of the FMU's monitoring equal coop.reduced_model (the
    plant's own matrices) to rounding, and the norms are Frobenius norms."""
    rng = np.random.default_rng(5)
    for P in (coop.paper_P(), coop.physical_P()):
        for _ in range(5):
            q, qd = rng.uniform(-1.2, 1.7, 2), rng.uniform(-1, 1, 2)
            M1, C1, G1 = cr.true_terms(q, qd, P, GEO)
            Ml, Cl, Gl = cr.true_lists(q, qd, P, GEO)
            np.testing.assert_allclose(Ml, M1.ravel(), rtol=1e-13, atol=1e-16)
            np.testing.assert_allclose(Cl, C1.ravel(), rtol=1e-13, atol=1e-16)
            np.testing.assert_allclose(Gl, G1, rtol=1e-13, atol=1e-16)
            np.testing.assert_allclose(cr.true_norms(q, qd, P, GEO),
                                       [np.linalg.norm(M1), np.linalg.norm(C1), np.linalg.norm(G1)],
                                       rtol=1e-13)
            w = rng.normal(scale=0.05, size=cr.weight_count(net))
            c = cr.rbf_control(q, qd, q, qd, (0.0, 0.0), w, 0.0, lambda_d=2.0, net=net)
            np.testing.assert_allclose(cr.estimate_norms(c, q, qd, P, GEO), [
                np.linalg.norm(c.M_hat), np.linalg.norm(c.C_hat), np.linalg.norm(c.G_hat),
                np.linalg.norm(M1), np.linalg.norm(C1), np.linalg.norm(G1),
                np.linalg.norm(c.M_hat - M1), np.linalg.norm(c.C_hat - C1),
                np.linalg.norm(c.G_hat - G1)], rtol=1e-12)
            r = rng.normal(size=2)
            ML = coop.reduced_model(q, qd, P, GEO).ML
            assert cr.tracking_energy(q, r, P, GEO) == pytest.approx(0.5 * r @ ML @ r, rel=1e-13)


# ------------------------------------------------------------------- closed-loop oracles
def _fitted_weights(net):
    """Ridge least-squares fit of the 15 networks to the true M^1, C^1, G^1 near the path."""
    rng = np.random.default_rng(6)
    P = coop.paper_P()
    Xq, Xz, Ym, Yc, Yg = [], [], [], [], []
    for t in np.linspace(0.0, 2 * math.pi, 600):
        d = desired_joint_trajectory(t)
        q, qd = d.q + rng.normal(scale=0.01, size=2), d.qd + rng.normal(scale=0.05, size=2)
        M1, C1, G1 = cr.true_terms(q, qd, P, GEO)
        Xq.append(net.q.basis(q))
        Xz.append(net.z.basis(np.r_[q, qd]))
        Ym.append(M1.ravel())
        Yc.append(C1.ravel())
        Yg.append(G1)
    Xq, Xz = np.array(Xq), np.array(Xz)

    def fit(X, Y):
        return np.linalg.solve(X.T @ X + 1e-8 * np.eye(X.shape[1]), X.T @ np.array(Y)).T

    return np.concatenate((fit(Xq, Ym).ravel(), fit(Xq, Yg).ravel(), fit(Xz, Yc).ravel()))


@pytest.fixture(scope="module")
def learning_runs():
    """6 s of the sampled loop (section 4.2 data): fitted weights without learning, zero weights
    without learning, zero weights with the paper's learning rates."""
    frozen = cr.PAPER_RBF_GAINS._replace(Gamma=1e-300, Q=1e-300, U=1e-300)
    s_frozen = rbf_setup(gains=frozen)
    w_fit = _fitted_weights(s_frozen.net)
    out = {}
    out["fitted"] = sampled_reference_ge_rbf(t_end=6.0, setup=s_frozen, weights0=w_fit)
    out["frozen"] = sampled_reference_ge_rbf(t_end=6.0, setup=s_frozen)
    out["learning"] = sampled_reference_ge_rbf(t_end=6.0, setup=rbf_setup())
    return out


def test_fitted_networks_give_the_ideal_closed_loop(learning_runs):
    """With the networks fitted to the true model (max fit error ~1e-3) the law (81) tracks to
    4.3e-6 rad and holds lambda within 1e-3 N of lambda_d (measured); asserted 2e-5 rad and
    0.01 N.  This checks the assembly of (78)-(81) against the plant in closed loop."""
    s = run_summary(learning_runs["fitted"])
    assert s["max_abs_e"] < 2e-5
    assert s["lambda_min"] > 1.99 and s["lambda_max"] < 2.01


def test_learning_reduces_the_tracking_error(learning_runs):
    """Theorem 3 in practice: from zero weights, learning by (86)-(88) reduces the peak error
    from 6.5e-3 rad (no learning) to 5.9e-4 rad over 6 s (measured); asserted a factor > 5.
    A sign error in (86)-(88) makes it grow instead."""
    frozen = run_summary(learning_runs["frozen"])["max_abs_e"]
    learning = run_summary(learning_runs["learning"])["max_abs_e"]
    assert learning < frozen / 5
