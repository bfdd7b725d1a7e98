"""SPR report of G(s) = (s + ψ)/(s² + kv s + kp), Fotouhi 1999 section 3.3.

Oracles: closed forms (poles, zero, Re G(0) = ψ/kp, ω_c = sqrt(ψ kp/(ψ − kv))), a bounded
scalar minimiser for the minimum of Re G(jω), and the agreement of three independent
numerical checks (``control.ispassive``, our KYP SDP, the analytic Ω certificate).
"""
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from armcosim.papers.fotouhi1999.analysis.spr import _ispassive, _joint_matrices, joint_spr, kyp_sdp, re_g, spr_margin, spr_report

pytestmark = pytest.mark.unit

PSI = 30.0 / 226.0


def test_case1_is_spr_with_full_report():
    rep = spr_report(225.0, 30.0)
    assert rep.spr and rep.verdict == "SPR" and rep.checks_agree
    for j in rep.joints:
        # double pole at -15 (kv^2 = 4 kp): np.roots splits a double root by ~ sqrt(eps) * 15 ~ 2e-7
        np.testing.assert_allclose(j.poles, [-15.0, -15.0], atol=1e-6)
        np.testing.assert_allclose(j.zeros, [-PSI], rtol=1e-12)
        assert j.re_at_zero == pytest.approx(PSI / 225.0, rel=1e-14)
        # infimum of Re G is the limit 0 as w -> inf, not attained
        assert j.min_re == 0.0 and math.isinf(j.omega_at_min)
        assert j.hf_limit == 30.0 - PSI
        # numerically, w^2 Re G(jw) = kv - psi + O(1/w^2): at w = 1e5 the correction is ~ 1e-7 relative
        w = 1e5
        assert w * w * float(re_g(w, 225.0, 30.0, PSI)) == pytest.approx(30.0 - PSI, rel=1e-6)
        assert j.failing_frequency is None and j.reasons == []
        assert j.passivity.trusted and j.passivity.status == "optimal"
        assert j.kyp_sdp.status == "optimal" and j.kyp_sdp.feasible
        assert j.margin == pytest.approx(PSI, rel=1e-14)
    assert rep.kyp_full.feasible


def test_failing_set_psi_above_kv_gives_reason_and_frequency():
    kp, kv, psi = 225.0, 30.0, 40.0
    j = joint_spr(kp, kv, psi)
    assert not j.spr
    # Re G = ((kv - psi) w^2 + psi kp)/|den|^2 changes sign at w_c = sqrt(psi kp/(psi - kv)) = 30 rad/s
    assert j.crossover == pytest.approx(30.0, rel=1e-14)
    assert j.failing_frequency == pytest.approx(30.0, rel=1e-14)
    assert "w > 30 rad/s" in j.reasons[0] and "psi = 40 > kv = 30" in j.reasons[0]
    assert j.hf_limit == -10.0
    # exact minimiser vs a bounded scalar minimiser (xatol 1e-10 rad/s): values agree to 1e-12 relative
    res = minimize_scalar(lambda w: float(re_g(w, kp, kv, psi)), bounds=(0.0, 1e3), method="bounded",
                          options={"xatol": 1e-10})
    assert j.min_re == pytest.approx(res.fun, rel=1e-12)
    assert j.omega_at_min == pytest.approx(res.x, rel=1e-6)   # flat minimum: w known to sqrt(tol)
    assert j.min_re <= j.grid_min                              # the exact one is never above the grid's
    assert j.checks_agree and j.passivity.trusted


def test_psi_equal_kv_is_positive_real_but_not_strictly():
    j = joint_spr(225.0, 30.0, 30.0)
    assert not j.spr and math.isinf(j.failing_frequency)
    assert "positive real at best" in j.reasons[0]
    assert j.passivity.passive and not j.passivity.shifted_passive   # PR yes, SPR no
    assert j.checks_agree


def test_negative_psi_fails_at_zero_frequency():
    j = joint_spr(225.0, 30.0, -1.0)
    assert j.failing_frequency == 0.0 and j.re_at_zero < 0
    assert any("zero at s = 1" in r for r in j.reasons)
    assert j.checks_agree


GRID = [(kp, kv, psi) for kp in (25.0, 225.0, 900.0) for kv in (5.0, 30.0)
        for psi in (kv / (1.0 + kp), 0.5 * kv, 1.5 * kv, -1.0)]


@pytest.mark.parametrize("kp, kv, psi", GRID)
def test_ispassive_and_kyp_agree_with_analytic_verdict(kp, kv, psi):
    j = joint_spr(kp, kv, psi)
    assert j.spr == (kv > psi > 0)                     # eq. (27) with kp > 0
    assert j.passivity.trusted, (j.passivity.status, j.passivity.shifted_status)
    assert j.passivity.spr == j.spr
    assert j.kyp_sdp.feasible == j.spr
    assert j.kyp_analytic.feasible == j.spr
    # the exact infimum is never above the grid minimum (grid min >= inf), and is close to it
    # when attained at finite w (grid spacing 8e-4 decades -> relative error < 1e-5)
    assert j.min_re <= j.grid_min + 1e-15
    if math.isfinite(j.omega_at_min) and j.min_re < 0:
        assert j.grid_min == pytest.approx(j.min_re, rel=1e-5)


@pytest.mark.parametrize("kp, kv, psi", [(225.0, 30.0, PSI), (225.0, 30.0, 20.0), (100.0, 5.0, 1.0), (400.0, 50.0, 5.0)])
def test_spr_margin_is_the_largest_passive_shift(kp, kv, psi):
    eps = spr_margin(kp, kv, psi)
    A, B, C = _joint_matrices(kp, kv, psi)
    # 10 % inside / outside the analytic margin: wide enough for the SDP's 1e-7 feasibility tolerance
    ok_in, st_in = _ispassive(A + 0.9 * eps * np.eye(2), B, C)
    ok_out, st_out = _ispassive(A + 1.1 * eps * np.eye(2), B, C)
    assert ok_in and st_in == "optimal"
    assert not ok_out and st_out == "primal infeasible"
    assert kyp_sdp(A + 0.9 * eps * np.eye(2), B, C).feasible
    assert not kyp_sdp(A + 1.1 * eps * np.eye(2), B, C).feasible


def test_spr_margin_at_a_pole_zero_cancellation_is_the_realization_margin():
    # kp - kv psi + psi^2 = 0: the zero at -10 cancels the pole at -10, G = 1/(s + 40).
    # The realization (15) keeps the mode at -10, so the strict KYP certificate (P > 0) stops
    # at eps = 10, while ispassive (P >= 0 only) still accepts the shifted, unstable realization.
    kp, kv, psi = 400.0, 50.0, 10.0
    eps = spr_margin(kp, kv, psi)
    assert eps == 10.0
    A, B, C = _joint_matrices(kp, kv, psi)
    assert kyp_sdp(A + 0.9 * eps * np.eye(2), B, C).feasible
    assert not kyp_sdp(A + 1.1 * eps * np.eye(2), B, C).feasible
    assert _ispassive(A + 1.1 * eps * np.eye(2), B, C) == (True, "optimal")
