"""``scenarios/ge_rbf.toml`` through the master: the RBF controller swapped into the Ge 2000
system, against both references, and side by side with the model-based controller.

Oracles and tolerances
----------------------
* ``sampled_reference_ge_rbf`` computes the loop the master is expected to compute (Jacobi,
  plant lambda through its direct feedthrough, torques held, RK4 plant, Euler weights and
  force integral; an adapter check -- it shares the model functions): same arithmetic, agreement to rounding (measured 3e-12 on lambda after
  12566 steps; asserted 1e-10).
* ``reference_ge_rbf`` (continuous, rtol 1e-9) differs by the O(h) zero-order-hold and Euler
  error: measured at h = 1 ms over the full run |theta| 1.5e-5 rad, |x| 7.8e-6 m,
  |lambda| 9.7e-3 N, |tau1| 1.4e-2 N m, ||G_hat|| 1.3e-2 N m, ||M_hat|| 1.8e-3; asserted with
  a 2.5x margin.  The order itself (ratio 2 when halving h) is checked without FMI in
  test_reference_ge_rbf.py.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from armcosim import run_scenario
from armcosim.papers.ge2000.reference_rbf import (GE_RBF_T_END, rbf_setup, reference_ge_rbf, run_summary,
                                       sampled_reference_ge_rbf)
from armcosim.papers.ge2000.setup import ge_inputs

pytestmark = pytest.mark.integration

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
RBF = SCENARIOS / "ge_rbf.toml"
MODEL_BASED = SCENARIOS / "ge_model_based.toml"

#: reference field -> co-simulation column
COLUMNS = {"theta1": "plant.theta[1]", "theta2": "plant.theta[2]", "dtheta1": "plant.dtheta[1]",
           "x": "plant.x", "lambda": "plant.lambda", "e1": "controller.e[1]",
           "tau1": "controller.tau[1]", "f2": "controller.f2", "V": "controller.V",
           "M_hat_norm": "controller.M_hat_norm", "C_hat_norm": "controller.C_hat_norm",
           "G_hat_norm": "controller.G_hat_norm", "G_norm": "controller.G_norm",
           "Theta_norm": "controller.Theta_norm", "z": None}


@pytest.fixture(scope="module")
def run(fmu_dir):
    return run_scenario(RBF, progress=False)


@pytest.fixture(scope="module")
def setup(fmu_dir):
    """The references' inputs read from the scenario the co-simulation runs (the same numbers)."""
    g = ge_inputs(RBF)
    assert g.controller == "rbf" and g.step == 1e-3 and g.n_substeps == 1
    return rbf_setup(**g.kwargs)


def test_scenario_differs_from_the_model_based_one_only_in_the_controller():
    """The swap is one ``fmu = "..."`` line plus the controller's own parameter table (the
    two laws have different parameters); plant, trajectory, wiring and experiment are equal."""
    a = tomllib.loads(MODEL_BASED.read_text())
    b = tomllib.loads(RBF.read_text())
    assert a["components"]["controller"]["fmu"] == "CoopAdaptiveController.fmu"
    assert b["components"]["controller"]["fmu"] == "CoopRBFController.fmu"
    for doc in (a, b):
        del doc["components"]["controller"]
        doc.pop("description")
        doc["metadata"].pop("paper")
    assert a == b


def test_matches_the_sampled_reference_to_rounding(run, setup):
    d = run.data
    s = sampled_reference_ge_rbf(step=1e-3, t_end=float(d["time"][-1]), output_every=10, setup=setup)
    sub = d[::10]
    assert len(sub) == len(s)
    np.testing.assert_array_equal(sub["time"], s["time"])
    for field, col in COLUMNS.items():
        if col is not None:
            scale = max(1.0, float(np.max(np.abs(s[field]))))
            assert np.max(np.abs(sub[col] - s[field])) < 1e-10 * scale, col
    assert np.max(np.abs(sub["controller.force_integral"] - 15.0 * s["z"])) < 1e-10


def test_matches_the_continuous_reference_to_O_h(run, setup):
    d = run.data
    sub = d[::10]
    ref = reference_ge_rbf(t_end=GE_RBF_T_END, dt_output=0.01, rtol=1e-9, atol=1e-11, setup=setup)[:len(sub)]
    np.testing.assert_allclose(sub["time"], ref["time"], atol=1e-12)
    for field, tol in (("theta1", 4e-5), ("theta2", 4e-5), ("x", 2e-5), ("lambda", 2.5e-2),
                       ("tau1", 3.5e-2), ("G_hat_norm", 3.5e-2), ("M_hat_norm", 5e-3)):
        assert np.max(np.abs(sub[COLUMNS[field]] - ref[field])) < tol, field


def test_issue_targets(run):
    """|e^1| < 2e-3 rad after 2 s (measured 7.0e-4); lambda bounded: [1.553, 2.309] N measured,
    asserted [1.4, 2.5]; the constraint holds to rounding; the object follows (114) to
    5.6e-4 m after 2 s (measured; asserted 1e-3 m)."""
    d = run.data
    t = d["time"]
    e = np.maximum(np.abs(d["controller.e[1]"]), np.abs(d["controller.e[2]"]))
    assert np.max(e[t >= 2.0]) < 2e-3
    assert d["plant.lambda"].min() > 1.4 and d["plant.lambda"].max() < 2.5
    for f in ("phi", "dphi", "ddphi", "dyn_residual"):
        assert np.max(np.abs(d[f"plant.{f}"])) < 1e-13, f
    assert np.max(np.abs(d["plant.x"] - d["trajectory.x_d"])[t >= 2.0]) < 1e-3


def test_swap_by_the_fmu_line_alone(fmu_dir, tmp_path, run):
    """ge_model_based.toml with only the fmu line changed and the controller's parameter table
    removed (the RBF defaults are the values of ge_rbf.toml) gives the ge_rbf run bit for bit."""
    text = MODEL_BASED.read_text()
    assert text.count('fmu = "CoopAdaptiveController.fmu"') == 1
    text = text.replace('fmu = "CoopAdaptiveController.fmu"', 'fmu = "CoopRBFController.fmu"')
    lines, out, skip = text.splitlines(), [], False
    for line in lines:
        if line.strip() == "[components.controller.parameters]":
            skip = True
            continue
        if skip and line.startswith("["):
            skip = False
        if not skip:
            out.append(line)
    swapped = tmp_path / "swapped.toml"
    swapped.write_text("\n".join(out) + "\n")
    d = run_scenario(swapped, stop=2.0, progress=False).data
    ref = run.data[:len(d)]
    for col in ("controller.tau[1]", "controller.f2", "plant.lambda", "controller.G_hat_norm"):
        assert d[col].tobytes() == ref[col].tobytes(), col


def test_side_by_side_with_the_model_based_controller(fmu_dir, run):
    """The paper (section 4.2): "not much difference in the accuracy ... of position tracking"
    holds (max |e| after 2 s: RBF 7.0e-4, model-based 5.9e-4 rad -- within 2x, asserted 3x).
    The controller's cost per step (RBF against model-based) is measured, not asserted, by
    benchmarks/bench_component_costs.py.  Force: see the notes."""
    mb = run_scenario(MODEL_BASED, progress=False)
    s_rbf, s_mb = run_summary(_fields(run.data)), run_summary(_fields(mb.data))
    assert s_rbf["max_abs_e_after"] < 3.0 * s_mb["max_abs_e_after"]
    assert s_mb["max_abs_e_after"] < 3.0 * s_rbf["max_abs_e_after"]


def _fields(d):
    """A co-simulation table under the reference's field names (for run_summary)."""
    names = {"time": "time", "e1": "controller.e[1]", "e2": "controller.e[2]", "lambda": "plant.lambda"}
    out = np.zeros(len(d), dtype=[(k, float) for k in names])
    for k, c in names.items():
        out[k] = d[c]
    return out
