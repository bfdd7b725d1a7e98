"""Co-simulation (master + FMUs) vs python-control on the linear error system (15).

Case 1 with exact estimates (p_hat0 = true masses, estimation off) and the arm started
δ = 1e-4 rad off the trajectory in φ1. With exact parameters the continuous loop is exactly
ë = −Kv ė − Kp e, so ``control.input_output_response`` of eq. (15) from x0 = [−δ, 0, 0, 0] is
the continuous answer. The co-simulation differs by its zero-order hold: the torque (and
φ̈_d) are held over each communication step h. We remove the trajectory-tracking part of the
hold error by subtracting an unperturbed run (``Δe = e(δ) − e(0)``) and compare Δe with

* the continuous response: the difference is the hold's O(h) effect, which we *predict*
  with the sampled-data model of the same loop (``control.c2d`` zoh of the double
  integrator closed with a_k = −kp e_k − kv ė_k): at h = 1 ms it is 2.85e-7 rad on e1
  (0.29 % of δ) and 4.47e-6 rad/s on ė1 (0.8 % of max|ė1| = 5.5e-4 rad/s). Tolerance:
  the predicted effect + 5 %;
* the sampled-data response: what is left (4.5e-10 rad, 5e-9 rad/s at 1 ms, i.e. 0.2 % of
  the hold effect) comes from M(φ), Q(φ, φ̇) moving inside a step. Tolerance: 2 % of the
  hold effect, showing that the hold is the whole story;
* halving h halves the difference (first order): ratio in [1.9, 2.1] (measured 2.00, 2.01).
"""
import numpy as np
import pytest

import armcosim
from armcosim.papers.fotouhi1999.analysis.linearize import linear_error_response, sampled_error_response

pytestmark = pytest.mark.integration

DELTA = 1e-4
PHI0_1 = -0.13744787850815865          # scenario's phi0[1]: on the trajectory at t = 0
EXACT = {"controller.estimate[1]": False, "controller.estimate[2]": False,
         "controller.p_hat0[1]": 4.0, "controller.p_hat0[2]": 2.0}
COLS = (("controller.e[1]", 0), ("controller.de[1]", 1), ("controller.e[2]", 2), ("controller.de[2]", 3))


def _differential(scenario, step):
    runs = [armcosim.run_scenario(scenario, stop=1.0, step=step, progress=False,
                                  set={**EXACT, "plant.phi0[1]": PHI0_1 + d}).data for d in (DELTA, 0.0)]
    t = runs[0]["time"]
    d = np.column_stack([runs[0][c] - runs[1][c] for c, _ in COLS])
    raw = np.column_stack([runs[0][c] for c, _ in COLS])
    base = np.column_stack([runs[1][c] for c, _ in COLS])
    return t, d, raw, base


@pytest.fixture(scope="module")
def runs(fmu_dir, scenarios_dir):
    scenario = scenarios_dir / "fotouhi_case1.toml"
    out = {}
    for h in (1e-3, 5e-4):
        t, d, raw, base = _differential(scenario, h)
        x0 = [-DELTA, 0.0, 0.0, 0.0]                      # e = phi_d - phi
        lin = linear_error_response(225.0, 30.0, t, x0)
        sd = sampled_error_response(225.0, 30.0, h, t.size - 1, x0)
        out[h] = (t, d, raw, base, lin, sd)
    return out


def test_cosim_matches_linear_response_within_the_hold_effect(runs):
    t, d, raw, base, lin, sd = runs[1e-3]
    assert t[-1] == pytest.approx(1.0) and d[0, 0] == pytest.approx(-DELTA, rel=1e-9)
    for k in (0, 1):
        hold = np.max(np.abs(sd[:, k] - lin[:, k]))       # predicted O(h) effect of the hold
        err = np.max(np.abs(d[:, k] - lin[:, k]))
        assert err <= 1.05 * hold, (k, err, hold)
        assert np.max(np.abs(d[:, k] - sd[:, k])) <= 0.02 * hold
    # the numbers quoted in the module docstring (h = 1 ms)
    assert np.max(np.abs(sd[:, 0] - lin[:, 0])) == pytest.approx(2.85e-7, rel=0.01)
    assert np.max(np.abs(sd[:, 1] - lin[:, 1])) == pytest.approx(4.47e-6, rel=0.01)
    # joint 2 is not excited: exact parameters decouple the joints; the residual coupling comes
    # from M, Q moving inside a step, O(h δ): below 1e-3 δ (measured 7.6e-9 rad)
    assert np.max(np.abs(d[:, 2])) <= 1e-3 * DELTA
    # without subtracting the unperturbed run, the hold's tracking error of the moving trajectory
    # (max 2.6e-7 rad on e1 at 1 ms) adds to the difference
    hold0 = np.max(np.abs(sd[:, 0] - lin[:, 0]))
    assert np.max(np.abs(raw[:, 0] - lin[:, 0])) <= 1.05 * hold0 + np.max(np.abs(base[:, 0]))


def test_difference_is_first_order_in_the_step(runs):
    errs = {}
    for h, (t, d, raw, base, lin, sd) in runs.items():
        errs[h] = [np.max(np.abs(d[:, k] - lin[:, k])) for k in (0, 1)]
    for k in (0, 1):
        ratio = errs[1e-3][k] / errs[5e-4][k]
        assert 1.9 <= ratio <= 2.1, (k, ratio)
