"""CoopRBFController through fmpy's FMI 2.0 C API: interface, equations, state, self-containment.

Oracles: the model functions of ``armcosim.models.coop_rbf`` (same code, so 1e-13), the
model-based CoopAdaptiveController's interface (for the one-line swap), and the FMU itself
(state round trips are bit-identical, no tolerance).
"""
from __future__ import annotations

import sys

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from armcosim.models import coop, coop_rbf as cr

pytestmark = pytest.mark.fmu

NAME = "CoopRBFController"
SHARED_OUTPUTS = ("tau[1]", "tau[2]", "f2", "e[1]", "e[2]", "r[1]", "r[2]", "e_lambda",
                  "force_integral", "lambda_cmd", "V")
INPUTS = {"theta[1]": 1.10, "theta[2]": 0.95, "dtheta[1]": 0.70, "dtheta[2]": -0.55,
          "theta_d[1]": 1.102, "theta_d[2]": 0.948, "dtheta_d[1]": 0.74, "dtheta_d[2]": -0.60,
          "ddtheta_d[1]": 0.9, "ddtheta_d[2]": -1.3, "lambda": 1.8, "lambda_d": 2.0}


def _md(fmu_dir, name):
    return read_model_description(str(fmu_dir / f"{name}.fmu"))


def test_model_description_is_valid_and_complete(fmu_dir):
    from fmpy.validation import validate_fmu
    path = fmu_dir / f"{NAME}.fmu"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert all(v.description for v in md.modelVariables)
    assert all(v.unit is not None for v in md.modelVariables if v.type == "Real")


def test_interface_matches_the_model_based_controller(fmu_dir):
    """The swap is the fmu line: same inputs (names, units), same actuator and monitoring
    outputs (names, units), the torques independent of the measured lambda (no algebraic
    loop with the plant's feedthrough lambda)."""
    rbf, mb = _md(fmu_dir, NAME), _md(fmu_dir, "CoopAdaptiveController")

    def by(md, causality):
        return {v.name: v.unit for v in md.modelVariables if v.causality == causality}
    assert by(rbf, "input") == by(mb, "input")
    outs_rbf, outs_mb = by(rbf, "output"), by(mb, "output")
    for name in SHARED_OUTPUTS:
        assert outs_rbf[name] == outs_mb[name], name
    deps = {o.variable.name: sorted(d.name for d in (o.dependencies or [])) for o in rbf.outputs}
    for name in ("tau[1]", "tau[2]", "f2"):
        assert "lambda" not in deps[name] and "lambda_d" in deps[name]
    assert deps["e_lambda"] == ["lambda", "lambda_d"]
    assert deps["Theta_norm"] == []


def test_outputs_and_step_match_the_model(driver):
    """Adapter test (expectations from the model it wraps, so blind to equation errors; the
    update law's own oracle is the element-by-element loop in test_rbf_models.py).
    Outputs at given inputs equal rbf_control / estimate_norms; after one doStep the weights
    are w + h w' (explicit Euler of (86)-(88)) and z = h e_lambda, seen through the torques."""
    d = driver(NAME)
    d.set({"Ks[1]": 0.8, "sigma2": 10.0, "sigma2_z": 20.0, "w0": 0.01})
    d.fmu.exitInitializationMode()
    d.set(INPUTS)
    u = INPUTS
    net = cr.paper_networks(sigma2=10.0, sigma2_z=20.0)
    gains = cr.PAPER_RBF_GAINS._replace(Ks=(0.8, 0.5))
    w = cr.initial_weights(net, value=0.01)
    args = ((u["theta[1]"], u["theta[2]"]), (u["dtheta[1]"], u["dtheta[2]"]),
            (u["theta_d[1]"], u["theta_d[2]"]), (u["dtheta_d[1]"], u["dtheta_d[2]"]),
            (u["ddtheta_d[1]"], u["ddtheta_d[2]"]))
    c = cr.rbf_control(*args, w, 0.0, lambda_d=2.0, net=net, gains=gains)
    norms = cr.estimate_norms(c, args[0], args[1], coop.paper_P())
    names = ("tau[1]", "tau[2]", "f2", "e[1]", "r[2]", "robust[1]", "e_lambda", "M_hat_norm",
             "C_hat_norm", "G_hat_norm", "M_norm", "C_norm", "G_norm", "M_err_norm", "V")
    want = [*c.tau, c.e[0], c.r[1], c.robust[0], 0.2, *norms[:7],
            cr.tracking_energy(args[0], c.r, coop.paper_P())]
    np.testing.assert_allclose(d.get(*names), want, rtol=1e-13, atol=1e-15)
    h = 1e-3
    d.fmu.doStep(0.0, h)
    w1 = w + h * cr.weight_rates(c, gains)
    z1 = h * 0.2
    c1 = cr.rbf_control(*args, w1, z1, lambda_d=2.0, net=net, gains=gains)
    np.testing.assert_allclose(d.get("tau[1]", "tau[2]", "f2", "force_integral"),
                               [*c1.tau, 15.0 * z1], rtol=1e-13, atol=1e-15)
    Th, A, B = cr.split_weights(w1, net)
    np.testing.assert_allclose(d.get("Theta_norm", "B_norm", "A_norm"),
                               [np.linalg.norm(Th), np.linalg.norm(B), np.linalg.norm(A)], rtol=1e-13)


def test_grid_parameters_change_the_networks(driver):
    d = driver(NAME)
    d.set({"grid_q[1]": 4, "grid_q[2]": 3, "grid_z[3]": 3, "w0": 0.5})
    d.fmu.exitInitializationMode()
    d.set(INPUTS)
    net = cr.paper_networks(grid_q=(4, 3), grid_z=(5, 6, 3, 2))
    lq = net.q.size
    assert d.get("Theta_norm")[0] == pytest.approx(0.5 * np.sqrt(6 * lq), rel=1e-14)
    assert d.get("A_norm")[0] == pytest.approx(0.5 * np.sqrt(6 * net.z.size), rel=1e-14)


def test_bad_parameters_are_rejected_at_initialisation(driver):
    d = driver(NAME)
    d.set({"sigma2": 0.0, "boundary": 0.0})
    d.poisoned = True
    with pytest.raises(FMICallException):
        d.fmu.exitInitializationMode()
    text = " ".join(d.messages)
    assert "CoopRBFController" in text and "boundary: expected > 0, got 0.0" in text, text


def _run(d, k0, n, seed):
    rng = np.random.default_rng([seed, k0])
    outs = [v.valueReference for v in d.md.modelVariables if v.causality == "output"]
    rows = []
    for k in range(k0, k0 + n):
        t = k * 1e-3
        d.set({name: val + 0.02 * np.sin(3 * t) + 1e-3 * rng.standard_normal()
               for name, val in INPUTS.items()})
        rows.append(d.fmu.getReal(outs))
        d.fmu.doStep(t, 1e-3)
    rows.append(d.fmu.getReal(outs))
    return np.array(rows)


def test_fmu_state_round_trips_are_bit_identical(driver):
    """getFMUstate/setFMUstate and serialise -> bytes -> deserialise (also into a fresh
    instance) restore the 1800 weights, z and everything else exactly (tobytes equality)."""
    a = driver(NAME)
    a.set({"Ks[2]": 0.7})
    a.fmu.exitInitializationMode()
    _run(a, 0, 30, seed=1)
    s = a.fmu.getFMUstate()
    blob = bytes(a.fmu.serializeFMUstate(s))
    first = _run(a, 30, 40, seed=2)
    a.fmu.setFMUstate(s)
    again = _run(a, 30, 40, seed=2)
    a.fmu.freeFMUstate(s)
    b = driver(NAME)
    b.fmu.exitInitializationMode()
    _run(b, 0, 3, seed=4)
    r = b.fmu.deSerializeFMUstate(blob)
    b.fmu.setFMUstate(r)
    b.fmu.freeFMUstate(r)
    elsewhere = _run(b, 30, 40, seed=2)
    assert not np.array_equal(first[0], first[-1])
    assert first.tobytes() == again.tobytes()
    assert first.tobytes() == elsewhere.tobytes()


def test_fmu_runs_without_the_package(run_without_package, fmu_dir, tmp_path):
    """Only fmpy + numpy + the FMU: importing armcosim raises in the probe interpreter, and
    the outputs there are bit for bit the ones the same FMU gives in this process (where
    tests above check it against the model and the reference)."""
    from fmpy import extract, simulate_fmu
    opts = dict(stop_time=0.01, output_interval=0.005, start_values={"theta_d[1]": 0.01, "lambda_d": 2.0})
    r = simulate_fmu(extract(str(fmu_dir / "CoopRBFController.fmu"), unzipdir=str(tmp_path / "here")), **opts)
    expected = [float(r[c][-1]) for c in ("tau[1]", "tau[2]", "f2", "B_norm")]
    assert expected[0] != 0.0 and expected[3] > 0.0
    run_without_package(f'''
        unz = extract(folder + "/CoopRBFController.fmu", unzipdir=work + "/rbf")
        r = simulate_fmu(unz, **{opts!r})
        got = [float(r[c][-1]) for c in ("tau[1]", "tau[2]", "f2", "B_norm")]
        assert got == {expected!r}, got
    ''')
