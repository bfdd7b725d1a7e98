"""Monolithic reference of the section 4.1 closed loop: what the paper's theorem 1 claims.

Scenario: ``armcosim.papers.ge2000.reference`` defaults (section 4.1 numbers, start on the desired
trajectory, ``t_end = 4 pi`` s, DOP853 with rtol 1e-10, atol 1e-12).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from armcosim.models import coop
from armcosim.papers.ge2000.reference import FIELDS, GE_T_END, reference_ge

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module", params=["paper", "physical"])
def run(request):
    return request.param, reference_ge(parameter_set=request.param)


def test_result_layout(run):
    _, out = run
    assert out.dtype.names == FIELDS and FIELDS[0] == "time"
    assert out["time"][0] == 0.0 and out["time"][-1] == GE_T_END
    assert np.all(np.isfinite(out.view((float, len(FIELDS)))))


def test_joint_tracking_error_below_1e_3_after_1s(run):
    """Theorem 1: e^1 -> 0.  Issue requirement: |e^1| < 1e-3 rad for t >= 1 s (measured
    5.9e-4 rad with the paper P, 5.7e-4 with the physical P); the integrator's own error
    is ~1e-9 rad, far below the margin."""
    _, out = run
    late = out["time"] >= 1.0
    emax = np.max(np.maximum(np.abs(out["e1"]), np.abs(out["e2"]))[late])
    assert emax < 1e-3
    # and it keeps shrinking: the last period's error is below the first's
    t = out["time"]
    first = np.max(np.abs(out["e1"][t < 2 * math.pi]))
    last = np.max(np.abs(out["e1"][t >= GE_T_END - 2 * math.pi]))
    assert last < first


def test_force_bounded_near_lambda_d(run):
    """Theorem 1: e_lambda bounded.  Measured lambda in [1.13, 2.55] N over the run
    (lambda_d = 2 N) and |e_lambda| <= 0.55 N after the first quarter period; bounds
    asserted with ~10 % margin: lambda in [1.0, 2.7] N, |e_lambda| < 0.6 N for t >= 1.6 s."""
    _, out = run
    assert out["lambda"].min() > 1.0 and out["lambda"].max() < 2.7
    late = out["time"] >= 1.6
    assert np.max(np.abs(out["e_lambda"][late])) < 0.6
    # the force integral z stays small: the mean force error is small
    assert abs(np.mean(out["e_lambda"])) < 0.02


def test_lyapunov_non_increasing_and_identity(run):
    """(47): V' = -r^T K r <= 0.  V(t) + int r^T K r = V(0) to the integrator's accuracy
    (measured 4e-13 J; tolerance 1e-9 J against V(0) = 7e-3 J), and V never increases
    between output points by more than that tolerance."""
    _, out = run
    V, D = out["V"], out["D"]
    assert np.max(np.abs(V + D - V[0])) < 1e-9
    assert np.max(np.diff(V)) < 1e-9
    assert V[-1] < 0.3 * V[0]


def test_constraint_and_dynamics_residuals(run):
    """Independent coordinates: Phi, Phi', Phi'' are rounding-level (1e-13) and the
    unreduced equations (16) hold to 1e-12 along the whole run."""
    _, out = run
    for f in ("phi", "dphi", "ddphi"):
        assert np.max(np.abs(out[f])) < 1e-13, f
    assert np.max(out["dyn_residual"]) < 1e-12


def test_parameters_move_towards_truth(run):
    """P_hat does not converge within two periods (theorem 1 only gives boundedness) but
    the estimation error shrinks: |P_tilde(t_end)| < 0.8 |P_tilde(0)|."""
    name, out = run
    P = coop.plant_P(parameter_set=name)
    Ph = np.array([[out[f"p_hat{i}"][k] for i in range(1, 8)] for k in (0, -1)])
    e0, e1 = np.linalg.norm(P - Ph[0]), np.linalg.norm(P - Ph[1])
    assert e1 < 0.8 * e0


def test_reference_converged_in_tolerance():
    """Self-convergence: rtol 1e-8 vs the default 1e-10 over 2 s differ by < 1e-7 rad and
    < 1e-5 N, so the default run's error is well below every co-simulation tolerance."""
    a = reference_ge(t_end=2.0, dt_output=0.05)
    b = reference_ge(t_end=2.0, dt_output=0.05, rtol=1e-8, atol=1e-10)
    assert np.max(np.abs(a["theta1"] - b["theta1"])) < 1e-7
    assert np.max(np.abs(a["lambda"] - b["lambda"])) < 1e-5


@pytest.mark.slow
def test_parameter_and_force_convergence_under_persistent_excitation():
    """Theorem 2 over 10 periods (2 pi each): |P_tilde| and max |e_lambda| per period
    decrease monotonically from period 1 on; measured |P_tilde| 0.267 -> 0.066 and
    max |e_lambda| 0.41 -> 0.081 N after 10 periods.  Asserted: monotone and final
    |P_tilde| < 0.1, max |e_lambda| < 0.1 N in the last period."""
    out = reference_ge(t_end=20 * math.pi, dt_output=0.02, rtol=1e-9, atol=1e-11)
    P = coop.paper_P()
    t = out["time"]
    ptil, elam = [], []
    for k in range(10):
        m = (t >= 2 * math.pi * k) & (t <= 2 * math.pi * (k + 1))
        ptil.append(np.linalg.norm(P - np.array([out[f"p_hat{i}"][m][-1] for i in range(1, 8)])))
        elam.append(np.max(np.abs(out["e_lambda"][m])))
    assert np.all(np.diff(ptil) < 0), ptil
    assert np.all(np.diff(elam[1:]) < 0), elam
    assert ptil[-1] < 0.1 and elam[-1] < 0.1
