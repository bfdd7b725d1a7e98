"""Promises of the linear analysis that hold for a whole family of gains (hypothesis).

Oracles, each computed here without the function under test:

* the SPR margin: the eigenvalues of the error dynamics ė = A e, A = [[0, 1], [−kp, −kv]]
  (``numpy.linalg.eigvals``), the zero −ψ and the high-frequency limit kv − ψ of G(s); and,
  as a second check, positive realness of the shifted G(s − ε) read off a dense frequency
  grid of its real part written out here and the roots of its denominator;
* Hurwitz: the Routh-Hurwitz criterion of s² + kv s + kp (kp > 0 and kv > 0), including the
  boundary, where a pole sits on the imaginary axis;
* the Appendix-1 Γ: a direct bounded least-squares solve (``scipy.optimize.lsq_linear``) of
  all four entries of U0ᵀ diag(γ) U0 = T, the Frobenius norm written out with no weights.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings, strategies as st
from scipy.optimize import lsq_linear

from armcosim.papers.fotouhi1999.analysis.appendix1 import estimate_gamma
from armcosim.papers.fotouhi1999.analysis.spr import joint_spr, spr_margin

pytestmark = pytest.mark.unit

gain = st.floats(min_value=0.5, max_value=2000.0, allow_nan=False)
rate = st.floats(min_value=0.5, max_value=200.0, allow_nan=False)


def slowest_decay(kp: float, kv: float) -> float:
    """min −Re λ over the eigenvalues of the joint's error dynamics."""
    lam = np.linalg.eigvals(np.array([[0.0, 1.0], [-kp, -kv]]))
    return float(np.min(-lam.real))


@settings(max_examples=300, deadline=None)
@given(kp=gain, kv=rate, frac=st.floats(min_value=0.01, max_value=0.99))
def test_spr_margin_is_set_by_the_slowest_pole_zero_or_rolloff(kp, kv, frac):
    """ε* = min(ψ, kv − ψ, slowest decay rate of the error dynamics) for 0 < ψ < kv.

    Overdamped gains (kv² > 4 kp, real poles) are where the slow pole, not kv/2, binds: the
    family covers both sides (kv up to 200, kp down to 0.5). Tolerance: the eigenvalues are
    accurate to ~1e-12 relative except near the double pole kv² = 4 kp, where they split by
    sqrt(eps)·kv; 1e-6 relative plus 1e-9 absolute covers both."""
    psi = frac * kv
    expected = max(0.0, min(psi, kv - psi, slowest_decay(kp, kv)))
    assert spr_margin(kp, kv, psi) == pytest.approx(expected, rel=1e-6, abs=1e-9)


def _shifted_is_pr(kp, kv, psi, eps) -> bool:
    """G(s − ε) positive real, from its own coefficients: Hurwitz denominator (closed left
    half-plane roots of s² + (kv − 2ε) s + kp − kv ε + ε²), zero −(ψ − ε) ≤ 0 and
    Re G(jω − ε) ≥ 0 on a dense grid, with Re written out as ((kv'−ψ')ω² + ψ'kp')/|den|²."""
    kv2, kp2, psi2 = kv - 2 * eps, kp - kv * eps + eps * eps, psi - eps
    if np.max(np.roots([1.0, kv2, kp2]).real) > 0.0 or psi2 < 0.0:
        return False
    w = np.concatenate([[0.0], np.logspace(-4, 5, 4001)])
    w2 = w * w
    num = (kv2 - psi2) * w2 + psi2 * kp2
    return bool(np.all(num >= -1e-9 * (abs(kv2 - psi2) * w2 + abs(psi2 * kp2))))


@settings(max_examples=60, deadline=None)
@given(kp=st.floats(min_value=1.0, max_value=900.0), kv=st.floats(min_value=1.0, max_value=120.0),
       frac=st.floats(min_value=0.05, max_value=0.95))
def test_spr_margin_is_the_largest_positive_real_shift(kp, kv, frac):
    """Just inside ε* the shifted G is positive real, 2 % outside it is not."""
    psi = frac * kv
    eps = spr_margin(kp, kv, psi)
    assume(eps > 1e-3)
    assert _shifted_is_pr(kp, kv, psi, 0.98 * eps)
    assert not _shifted_is_pr(kp, kv, psi, 1.02 * eps)


@settings(max_examples=200, deadline=None)
@given(kp=st.one_of(st.just(0.0), st.floats(min_value=1e-3, max_value=500.0), st.floats(min_value=-50.0, max_value=-1e-3)),
       kv=st.one_of(st.just(0.0), st.floats(min_value=1e-3, max_value=60.0), st.floats(min_value=-20.0, max_value=-1e-3)),
       psi=st.floats(min_value=0.01, max_value=10.0))
def test_hurwitz_is_routh_hurwitz_including_poles_on_the_imaginary_axis(kp, kv, psi):
    """s² + kv s + kp has both roots in the open left half-plane iff kp > 0 and kv > 0; at
    kv = 0 (poles ±j√kp) or kp = 0 (a pole at 0) it is not Hurwitz and the report says so.
    (Gains are 0 or at least 1e-3 in size: a subnormal kv gives poles whose real part rounds
    to 0, where no floating-point root finder can tell the sides apart.)"""
    j = joint_spr(kp, kv, psi, ispassive=False, kyp=False)
    assert j.hurwitz == (kp > 0.0 and kv > 0.0)
    if not j.hurwitz:
        assert not j.spr and any(r.startswith("not Hurwitz") for r in j.reasons)
        assert spr_margin(kp, kv, psi) == 0.0


@pytest.mark.parametrize("kp, kv", [(100.0, 0.0), (0.0, 30.0), (0.0, 0.0)])
def test_a_pole_on_the_imaginary_axis_is_not_hurwitz(kp, kv):
    j = joint_spr(kp, kv, 0.5, ispassive=False, kyp=False)
    assert np.max(j.poles.real) == pytest.approx(0.0, abs=1e-12)       # on the axis, exactly
    assert not j.hurwitz and not j.spr


def _gamma_oracle(U: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, float]:
    """min over γ ≥ 0 of ‖U0ᵀ diag(γ) U0 − T‖_F, all four entries (no weights needed)."""
    r = U.shape[0]
    A = np.column_stack([np.outer(U[i], U[i]).ravel() for i in range(r)])   # 4 x r
    sol = lsq_linear(A, T.ravel(), bounds=(0.0, np.inf), method="bvls", tol=1e-14)
    return sol.x, float(np.linalg.norm(A @ sol.x - T.ravel()))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(rows=st.integers(min_value=1, max_value=3),
       entries=st.lists(st.integers(min_value=-300, max_value=300), min_size=6, max_size=6),
       tx=st.floats(min_value=0.1, max_value=5.0), match=st.sampled_from(["ef", "position"]))
def test_appendix1_gamma_is_the_frobenius_least_squares_solution(rows, entries, tx, match):
    """The diagonal Γ of Appendix 1 minimises the Frobenius misfit of U0ᵀ Γ U0 = T over γ ≥ 0.

    Checked against lsq_linear on the full 4-entry system (the off-diagonal entry counted
    twice, as the Frobenius norm does). The optimum value is unique, so the residuals must
    agree to 1e-9 relative; γ itself is unique when the 3 x r design matrix has full column
    rank (checked by its condition number) and must then agree to 1e-6 relative."""
    U = np.array(entries[: 2 * rows], dtype=float).reshape(rows, 2) / 100.0     # entries in steps of 0.01
    assume(all(np.linalg.norm(u) > 0.0 for u in U))
    est = estimate_gamma(U, tx, match=match)
    gamma, misfit = _gamma_oracle(U, est.target)
    ours = float(np.linalg.norm(U.T @ np.diag(est.gamma) @ U - est.target))
    scale = float(np.linalg.norm(est.target))
    assert ours == pytest.approx(misfit, rel=1e-9, abs=1e-12 * scale)
    assert est.residual == pytest.approx(ours / scale, rel=1e-9, abs=1e-15)
    design = np.column_stack([[U[i, 0] ** 2, U[i, 0] * U[i, 1], U[i, 1] ** 2] for i in range(rows)])
    if np.linalg.cond(design) < 1e4:
        np.testing.assert_allclose(est.gamma, gamma, rtol=1e-6, atol=1e-9 * max(1.0, float(np.max(gamma))))


def test_appendix1_gamma_weights_the_off_diagonal_entry_as_the_frobenius_norm_does():
    """A hand case where the weight decides: rows (1, 1) and (1, 0), target (4/tx²) I.

    γ1 u1ᵀu1 + γ2 u2ᵀu2 = [[γ1 + γ2, γ1], [γ1, γ1]]; the Frobenius misfit with c = 4/tx² is
    (γ1 + γ2 − c)² + 2 γ1² + (γ1 − c)², minimised at γ1 = c/3, γ2 = 2c/3 (set the gradient to
    zero: 2(γ1+γ2−c) + 4γ1 + 2(γ1−c) = 0 and γ1 + γ2 = c). Unweighted, the off-diagonal would
    count once and give γ1 = c/2."""
    tx = 0.5
    c = 4.0 / tx ** 2
    est = estimate_gamma(np.array([[1.0, 1.0], [1.0, 0.0]]), tx)
    np.testing.assert_allclose(est.gamma, [c / 3.0, 2.0 * c / 3.0], rtol=1e-12)
    # misfit² = 2 (c/3)² + (2c/3)² = 2c²/3 against ‖T‖_F = c √2
    assert est.residual == pytest.approx(math.sqrt(2.0 * c * c / 3.0) / (c * math.sqrt(2.0)), rel=1e-12)


@settings(max_examples=300, deadline=None)
@given(kp=st.floats(min_value=1.0, max_value=900.0),
       kv=st.one_of(st.floats(min_value=0.05, max_value=100.0), st.floats(min_value=-100.0, max_value=-0.05)),
       psi_rel=st.one_of(st.just(1.0), st.floats(min_value=-2.0, max_value=2.0)))
def test_min_re_is_the_infimum_over_every_frequency(kp, kv, psi_rel):
    """The reported min Re G(jω) is the infimum: never above Re G anywhere on a dense grid
    (ω from 1e-4 to 1e5 times √kp, Re G written out here), and equal, to 1e-8 relative, to
    that grid's minimum polished by a bounded scalar minimiser. Gains of both signs (a report is asked for any gains), ψ = kv exactly in a
    share of the cases (the numerator's ω² term vanishes there, and with kv < 0 the minimum
    is at the stationary point of the denominator)."""
    psi = psi_rel * kv
    j = joint_spr(kp, kv, psi, ispassive=False, kyp=False)
    def re(w):
        w2 = w * w
        return ((kv - psi) * w2 + psi * kp) / ((kp - w2) ** 2 + kv * kv * w2)

    w = np.concatenate([[0.0], np.logspace(-4, 5, 200001) * math.sqrt(kp)])
    grid = re(w)
    k = int(np.argmin(grid))
    low = float(grid[k])
    assert j.min_re <= low + 1e-12 * max(1.0, abs(low))
    if math.isfinite(j.omega_at_min) or j.min_re < 0.0:
        # the grid minimum polished between its neighbours (bounded Brent, scipy)
        from scipy.optimize import minimize_scalar
        lo_w, hi_w = w[max(k - 1, 0)], w[min(k + 1, len(w) - 1)]
        best = min(low, float(minimize_scalar(re, bounds=(lo_w, hi_w), method="bounded",
                                              options={"xatol": 1e-12 * hi_w}).fun))
        assert j.min_re == pytest.approx(best, rel=1e-8, abs=1e-15)
