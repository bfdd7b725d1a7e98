"""The section 4.2 closed loop without FMI: what theorem 3 claims, and the two references agree.

Scenario: ``armcosim.papers.ge2000.reference_rbf`` defaults (= ``scenarios/ge_rbf.toml``: section 4.2
numbers, sigma^2 = 40, K_s = 0.5 N m, zero initial weights, start on the desired trajectory,
12.566 s).  ``sampled_reference_ge_rbf`` is the 1 ms sampled-data loop; ``reference_ge_rbf``
the continuous loop (DOP853, 1805 states).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from armcosim.papers.ge2000.reference_rbf import (FIELDS, GE_RBF_T_END, reference_ge_rbf, run_summary,
                                       sampled_reference_ge_rbf, sweep)

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def sampled():
    return sampled_reference_ge_rbf(step=1e-3)


def test_layout(sampled):
    assert sampled.dtype.names == FIELDS and FIELDS[0] == "time"
    assert sampled["time"][0] == 0.0 and sampled["time"][-1] == pytest.approx(GE_RBF_T_END, abs=1e-12)
    assert np.all(np.isfinite(sampled.view((float, len(FIELDS)))))


def test_tracking_error_below_2e_3_after_2s(sampled):
    """Theorem 3 (e -> 0); issue target |e^1| < 2e-3 rad for t >= 2 s.  Measured 7.0e-4 rad,
    at t = 7.5 s: the error does not shrink yet over the first two periods (peaks 5.9e-4 and
    7.0e-4 rad) -- it does from the third on (slow test)."""
    s = run_summary(sampled)
    assert s["max_abs_e_after"] < 2e-3


def test_force_bounded(sampled):
    """Theorem 3: e_lambda bounded.  Measured lambda in [1.553, 2.309] N (lambda_d = 2 N);
    asserted [1.4, 2.5] N.  The force integral stays bounded (max |k_lambda z| measured
    2.33 N; asserted 3 N)."""
    lam = sampled["lambda"]
    assert lam.min() > 1.4 and lam.max() < 2.5
    assert np.max(np.abs(15.0 * sampled["z"])) < 3.0


def test_weights_bounded(sampled):
    """Theorem 3: theta, alpha, beta in L_inf.  Measured norms at 2 pi / at the end: 0.049 /
    0.064 (M nets), 0.093 / 0.113 (G), 0.033 / 0.029 (C); peak 0.197 (G); the change over the
    second period is below that over the first."""
    t = sampled["time"]
    half = np.searchsorted(t, 2 * math.pi)
    for f in ("Theta_norm", "B_norm", "A_norm"):
        v = sampled[f]
        assert v.max() < 0.5, f
        assert abs(v[-1] - v[half]) <= abs(v[half] - v[0]) * 1.05, f


def test_continuous_and_sampled_references_differ_by_O_h():
    """The co-simulation's zero-order hold and Euler updates are first order: against the
    continuous loop (rtol 1e-10; its own error vs rtol 1e-8 is 5e-10 rad, 8e-6 N) the sampled
    loop's max error over 4 s halves with the step (ratio measured 2.03-2.08 from 2 ms to
    0.5 ms; 4 ms is outside the asymptotic range, the boundary layer chatters).  At 1 ms:
    e 1.5e-5 rad, lambda 9.7e-3 N."""
    ref = reference_ge_rbf(t_end=4.0, rtol=1e-10, atol=1e-12)
    errs = []
    for h in (2e-3, 1e-3, 5e-4):
        s = sampled_reference_ge_rbf(step=h, t_end=4.0)
        idx = np.searchsorted(s["time"], ref["time"] - 1e-9)
        errs.append({f: np.max(np.abs(ref[f] - s[f][idx])) for f in ("e1", "lambda", "tau1")})
    assert errs[1]["e1"] < 5e-5 and errs[1]["lambda"] < 3e-2
    for a, b in zip(errs, errs[1:]):
        for f in a:
            assert 1.7 < a[f] / b[f] < 2.4, (f, a[f] / b[f])


def test_sweep_reports_each_combination():
    rows = sweep(sigma2s=[40.0], Ks_values=[0.0, 0.5], t_end=1.0)
    assert [(r["sigma2"], r["Ks"], r["status"]) for r in rows] == [(40.0, 0.0, "ok"), (40.0, 0.5, "ok")]
    # the robust term helps tracking (measured over 1 s: 6.0e-4 vs 5.2e-4 rad)
    assert rows[1]["max_abs_e"] < rows[0]["max_abs_e"]


@pytest.mark.slow
def test_paper_claims_over_20_periods():
    """Over 20 periods (40 pi s): position converges; the force error stays bounded but does
    NOT converge (max |e_lambda| per period 0.33 -> 0.27 N, rms 0.14 N throughout), unlike
    the model-based controller's (0.87 -> 0.016 N); ||G_hat|| does not approach ||G||."""
    T = math.floor(40 * math.pi * 1000) / 1000
    out = sampled_reference_ge_rbf(t_end=T, output_every=10)
    t = out["time"]
    P = 2 * math.pi
    el = np.abs(out["lambda"] - 2.0)
    e = np.maximum(np.abs(out["e1"]), np.abs(out["e2"]))
    first, last = t < P, t >= 19 * P
    assert e[last].max() < 0.1 * e[first].max()
    assert 0.5 * el[first].max() < el[last].max() < 1.0 * el[first].max()
    g = out["G_hat_norm"][last].mean() / out["G_norm"][last].mean()
    assert g > 3.0
