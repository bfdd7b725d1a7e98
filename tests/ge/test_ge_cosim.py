"""The Ge 2000 FMUs (CoopArmsPlant, CoopTrajectory, CoopAdaptiveController) and
``scenarios/ge_model_based.toml`` run through the master, against the monolithic reference.

Oracles and tolerances
----------------------
* ``sampled_reference_ge`` is the sampled-data loop the master is expected to compute
  (Jacobi with the plant's lambda resolved through its direct feedthrough, torques held,
  RK4 plant, Euler adaptation): same arithmetic, so agreement to rounding (1e-10). This
  is an adapter check of the master and the FMUs (it shares the model functions, so an
  equation error moves both); the equations have their own oracles in test_coop_models.py
  and test_ge_adaptive_oracle.py.
* ``reference_ge`` (continuous, rtol 1e-10) differs by the O(h) error of the zero-order
  hold and of the Euler adaptation: measured at h = 1 ms over the full scenario
  |theta| 1.9e-5 rad, |x| 7.6e-6 m, |lambda| 5.9e-3 N; asserted with a 2.5x margin, and
  the order checked by halving the step (error ratio 2 +- 0.3).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from armcosim import run_scenario
from armcosim.models import coop
from armcosim.models.coop_trajectory import desired_joint_trajectory
from armcosim.papers.ge2000.reference import reference_ge, sampled_reference_ge
from armcosim.papers.ge2000.setup import ge_inputs

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "ge_model_based.toml"
NAMES = ("CoopArmsPlant", "CoopTrajectory", "CoopAdaptiveController")


def _cosim(stop=None, step=None, set=None):
    return run_scenario(SCENARIO, stop=stop, step=step, set=set, progress=False).data


def _inputs(**kw):
    """The references' inputs read from the scenario the co-simulation runs (the same numbers)."""
    g = ge_inputs(SCENARIO, **kw)
    assert g.controller == "model-based"
    return g


@pytest.fixture(scope="module")
def full_run(fmu_dir):
    return _cosim()


# ------------------------------------------------------------------ scenario through the master
@pytest.mark.integration
def test_full_scenario_matches_references(full_run):
    d = full_run
    T = float(d["time"][-1])
    assert T == pytest.approx(12.566, abs=1e-12)
    # the exact sampled-data loop: rounding only (1e-10 on O(1) values after 12566 steps)
    g = _inputs()
    assert g.t_end == T and g.step == 1e-3
    s = sampled_reference_ge(step=g.step, t_end=g.t_end, output_every=10, n_substeps=g.n_substeps, **g.kwargs)
    sub = d[::10]
    assert len(sub) == len(s)
    for a, b in (("plant.theta[1]", "theta1"), ("plant.theta[2]", "theta2"),
                 ("plant.dtheta[1]", "dtheta1"), ("plant.lambda", "lambda"),
                 ("controller.p_hat[2]", "p_hat2"), ("controller.V", "V"), ("controller.f2", "f2")):
        assert np.max(np.abs(sub[a] - s[b])) < 1e-10, a
    # the continuous closed loop: O(h) co-simulation error, tolerances in the module docstring
    ref = reference_ge(t_end=T, dt_output=0.01, **g.kwargs)[:len(sub)]
    np.testing.assert_allclose(sub["time"], ref["time"], atol=1e-12)
    for a, b, tol in (("plant.theta[1]", "theta1", 5e-5), ("plant.theta[2]", "theta2", 5e-5),
                      ("plant.x", "x", 2e-5), ("plant.lambda", "lambda", 1.5e-2),
                      ("controller.p_hat[1]", "p_hat1", 5e-3)):
        assert np.max(np.abs(sub[a] - ref[b])) < tol, a


@pytest.mark.integration
def test_full_scenario_claims(full_run):
    """Issue targets in the co-simulation: |e| < 1e-3 rad after 1 s (measured 5.9e-4);
    lambda in [1.0, 2.7] N (measured [1.133, 2.547]); V non-increasing up to the
    discretisation: largest one-step increase 1.39e-6 J at the first step (O(h^2), see
    the next test), asserted < 2e-6 J, i.e. 3e-4 of V(0); constraint residuals rounding-level."""
    d = full_run
    t = d["time"]
    e = np.maximum(np.abs(d["controller.e[1]"]), np.abs(d["controller.e[2]"]))
    assert np.max(e[t >= 1.0]) < 1e-3
    assert d["plant.lambda"].min() > 1.0 and d["plant.lambda"].max() < 2.7
    V = d["controller.V"]
    assert np.max(np.diff(V)) < 2e-6
    assert V[-1] < 0.3 * V[0]
    for f in ("phi", "dphi", "ddphi", "dyn_residual"):
        assert np.max(np.abs(d[f"plant.{f}"])) < 1e-13, f
    # the object follows (114) and the tip the line on the object (113)
    assert np.max(np.abs(d["plant.x"] - d["trajectory.x_d"])[t >= 1.0]) < 5e-4
    assert np.max(np.abs(d["plant.tip_xo"] - d["plant.tip_yo"])) < 1e-13


@pytest.mark.integration
def test_cosimulation_error_is_first_order_in_the_step(fmu_dir):
    """Halving h halves the deviation from the continuous reference (ZOH + Euler: O(h)):
    ratio within 2 +- 0.3 for theta and lambda over 1 s.  The largest one-step increase
    of V is O(h^2): ratio 4 +- 1."""
    T = 1.0
    ref = reference_ge(t_end=T, dt_output=0.02, **_inputs().kwargs)
    errs, dV = [], []
    for h in (2e-3, 1e-3):
        d = _cosim(stop=T, step=h)
        sub = d[::int(round(0.02 / h))]
        errs.append((np.max(np.abs(sub["plant.theta[1]"] - ref["theta1"])),
                     np.max(np.abs(sub["plant.lambda"] - ref["lambda"]))))
        dV.append(np.max(np.diff(d["controller.V"])))
    for k in range(2):
        assert errs[0][k] / errs[1][k] == pytest.approx(2.0, abs=0.3), errs
    assert dV[0] / dV[1] == pytest.approx(4.0, abs=1.0), dV


@pytest.mark.integration
def test_physical_parameter_set(fmu_dir):
    """The physical P as a scenario choice: 1 s against the sampled reference (rounding)."""
    P = coop.physical_P().tolist()
    d = _cosim(stop=1.0, set={"plant.use_paper_P": False, "controller.p_true": P})
    kw = _inputs().kwargs
    assert kw.pop("parameter_set") == "paper"
    s = sampled_reference_ge(step=1e-3, t_end=1.0, parameter_set="physical", **kw)
    assert np.max(np.abs(d["plant.theta[1]"] - s["theta1"])) < 1e-10
    assert np.max(np.abs(d["controller.V"] - s["V"])) < 1e-12


# ------------------------------------------------------------------ single FMUs (fmpy C API)
# (the ``driver`` fixture is tests/conftest.py's: one instance through fmpy's FMI 2.0 C API)


@pytest.mark.fmu
@pytest.mark.parametrize("name", NAMES)
def test_model_descriptions(fmu_dir, name):
    from fmpy.validation import validate_fmu
    path = fmu_dir / f"{name}.fmu"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert all(v.description for v in md.modelVariables)
    assert all(v.unit is not None for v in md.modelVariables if v.type == "Real")


@pytest.mark.fmu
def test_plant_feedthrough_declared(fmu_dir):
    md = read_model_description(str(fmu_dir / "CoopArmsPlant.fmu"))
    deps = {o.variable.name: sorted(d.name for d in (o.dependencies or [])) for o in md.outputs}
    assert deps["lambda"] == ["f2", "tau[1]", "tau[2]"]
    assert deps["theta[1]"] == [] and deps["x"] == []


@pytest.mark.fmu
@pytest.mark.parametrize("model, setting, expected", [
    # the plant: an initial state off the constraint, with the value it requires
    ("CoopArmsPlant", {"x0": 0.2}, ("off the constraint (101)", "requires x = 0.1536572918")),
    # the trajectory: an unreachable path, with where
    ("CoopTrajectory", {"b": 0.7}, ("t = ", "(x_c, y_c)", "reach is [0, 0.6] m")),
    ("CoopAdaptiveController", {"Gamma[3]": -1.0}, ("Gamma: expected entries > 0",)),
])
def test_initialisation_refuses_bad_parameters_saying_why(driver, model, setting, expected):
    d = driver(model, stop=12.566)
    d.set(setting)
    d.poisoned = True
    with pytest.raises(FMICallException):
        d.fmu.exitInitializationMode()
    text = " ".join(d.messages)
    assert all(e in text for e in expected), text


@pytest.mark.fmu
def test_plant_outputs_match_the_model(driver):
    """Adapter test: outputs at a state and input equal the model functions the FMU wraps
    (1e-14: same code path). It cannot find an equation error; tests/ge/test_coop_models.py
    checks the equations against the textbook arm, energy and a KKT solve."""
    d = driver("CoopArmsPlant", stop=12.566)
    d.fmu.exitInitializationMode()
    tau = {"tau[1]": 1.1, "tau[2]": 0.4, "f2": 0.9}
    d.set(tau)
    des = desired_joint_trajectory(0.0)
    a1, a2, lam = coop.constrained_dynamics(des.q, des.qd, (1.1, 0.4, 0.9), coop.paper_P())
    got = d.get("ddtheta[1]", "ddtheta[2]", "lambda", "x", "phi")
    np.testing.assert_allclose(got, [a1, a2, lam, des.x, 0.0], atol=1e-14)


@pytest.mark.fmu
def test_fmus_run_without_the_package(run_without_package):
    run_without_package('''
        dirs = {n: extract(folder + "/" + n + ".fmu", unzipdir=work + "/" + n)
                for n in ("CoopArmsPlant", "CoopTrajectory", "CoopAdaptiveController")}
        r = simulate_fmu(dirs["CoopArmsPlant"], stop_time=0.05, output_interval=0.01,
                         start_values={"f2": 0.5})
        assert abs(r["phi"]).max() < 1e-14 and r["theta[1]"][-1] != r["theta[1]"][0], r
        for name in ("CoopTrajectory", "CoopAdaptiveController"):
            simulate_fmu(dirs[name], stop_time=0.01, output_interval=0.005)
    ''')
