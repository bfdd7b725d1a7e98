"""The efficient reference (``armcosim.papers.fotouhi1999.reference_fast``) against the project reference
(``armcosim.papers.fotouhi1999.reference``, the test oracle), and the array equations it uses against the
scalar ones.

Tolerances and why: the two references integrate with the same right-hand side (the same
scalar model functions in the same order, so the same doubles) and the same solver, so the
solver takes the same steps and the states sampled from the same dense output (phi, dphi,
p_hat) are *identical*. The other outputs are computed with numpy's element-wise cos, sin,
arccos, arctan2 instead of libm's, which may differ by an ulp; through the computed torque
(condition ~1e2) that gives differences up to ~7e-13 N.m on signals of ~60 N.m. Bound:
``|fast - project| <= 1e-12 * (1 + max|project|)`` per signal; an equation slip (a wrong
sign, a missing term, the wrong segment after an event) moves a signal by >1e-6.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from armcosim.papers.fotouhi1999 import reference, reference_fast
from armcosim.models import adaptive, kinematics, tlrm, vectorised

pytestmark = pytest.mark.fmu       # needs the built FMUs' start values (fmu_dir)

STATES = ("phi", "dphi", "p_hat")


@pytest.mark.parametrize("case, stop", [("fotouhi_case1", 3.0), ("fotouhi_case3", 3.0),
                                        ("fotouhi_case4b", 4.0), ("fotouhi_case1_native", 1.0)])
def test_fast_reference_agrees_with_the_project_reference(case, stop, fmu_dir, scenarios_dir):
    setup = reference.load_setup(scenarios_dir / f"{case}.toml", fmu_path=fmu_dir, stop=stop)
    fast = reference_fast.simulate(setup)
    slow = reference.simulate(setup)
    assert fast["resets"] == slow["resets"]
    assert np.array_equal(fast["time"], slow["time"])
    assert set(fast) == set(slow)
    for key in slow:
        if key in ("time", "resets"):
            continue
        a, b = np.asarray(fast[key]), np.asarray(slow[key])
        assert a.shape == b.shape, key
        if key in STATES:
            assert np.array_equal(a, b), f"{case}: state {key} differs"
        else:
            bound = 1e-12 * (1.0 + float(np.max(np.abs(b))))
            assert float(np.max(np.abs(a - b))) <= bound, f"{case}: {key}"


def test_fast_reference_resets_as_the_project_reference(fmu_dir, scenarios_dir):
    """Bounds that the estimates cross: the resets (time, slot, value) and the series agree."""
    setup = reference.load_setup(scenarios_dir / "fotouhi_case1.toml", fmu_path=fmu_dir, stop=2.0)
    setup.controller.update({"p_high[1]": 3.3, "p_low[2]": 1.6, "delta": 0.05})
    fast = reference_fast.simulate(setup)
    slow = reference.simulate(setup)
    assert len(slow["resets"]) >= 2
    assert fast["resets"] == slow["resets"]
    for key in STATES:
        assert np.array_equal(fast[key], slow[key]), key
    bound = 1e-12 * (1.0 + float(np.max(np.abs(slow["tau"]))))
    assert float(np.max(np.abs(fast["tau"] - slow["tau"]))) <= bound


def test_fast_reference_stops_with_a_reason_when_delta_is_zero_at_a_bound(fmu_dir, scenarios_dir):
    setup = reference.load_setup(scenarios_dir / "fotouhi_case1.toml", fmu_path=fmu_dir, stop=0.1)
    setup.controller.update({"p_high[2]": 2.0, "delta": 0.0})
    with pytest.raises(RuntimeError, match=r"p_hat\[2\] is reset to 2.0 again and again .* need delta > 0"):
        reference_fast.simulate(setup)


def test_native_scenario_reads_as_case1(fmu_dir, scenarios_dir):
    a = reference.load_setup(scenarios_dir / "fotouhi_case1.toml", fmu_path=fmu_dir)
    b = reference.load_setup(scenarios_dir / "fotouhi_case1_native.toml", fmu_path=fmu_dir)
    assert (a.plant, a.trajectory, a.controller, a.events) == (b.plant, b.trajectory, b.controller, b.events)


# ------------------------------------------------------------------------------ array equations

RTOL = 1e-13      # a few ulps of numpy-vs-libm transcendental functions, amplified by O(10)


def _close(a, b, what):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert np.all(np.abs(a - b) <= RTOL * (1.0 + np.abs(b))), what


@pytest.mark.parametrize("elbow", [1, -1])
def test_vectorised_trajectory_is_the_scalar_one(elbow):
    t = np.linspace(0.0, 20.0, 997)
    args = (0.4, 0.6, 0.3, 0.2, -0.3, 1.3, 0.9, 0.8, elbow)
    got = vectorised.ellipse_joint_trajectory(t, *args)
    want = np.array([kinematics.ellipse_joint_trajectory(float(x), *args) for x in t]).T
    for k in range(8):
        _close(got[k], want[k], f"output {k}")


def test_vectorised_trajectory_names_the_unreachable_time():
    t = np.linspace(0.0, 10.0, 101)
    with pytest.raises(ValueError, match="at t = "):
        vectorised.ellipse_joint_trajectory(t, 0.5, 0.5, 1.8, 0.2, 0.0, 1.0, 1.0, 1.0)


def test_vectorised_dynamics_and_torque_are_the_scalar_ones():
    rng = np.random.default_rng(3)
    n = 500
    x = rng.normal(0.0, 1.0, (4, n))
    x[2, ::7] = 0.0                                  # sign(0) of the Coulomb friction
    arm = tlrm.ArmParameters(m1=1.2, m2=0.7, I1=0.1, I2=0.05, fv1=0.3, fv2=0.2, fc1=0.4, fc2=0.1)
    p, fr = tlrm.base_parameters(arm), tlrm.friction_of(arm)
    tau = rng.normal(0.0, 20.0, (2, n))
    got = vectorised.forward_dynamics(*x, *tau, p, arm.g, fr)
    want = np.array([tlrm.forward_dynamics(*map(float, x[:, i]), *map(float, tau[:, i]), p, arm.g, fr)
                     for i in range(n)]).T
    _close(got[0], want[0], "ddphi1")
    _close(got[1], want[1], "ddphi2")
    e = rng.normal(0.0, 0.01, (4, n))
    dd = rng.normal(0.0, 1.0, (2, n))
    theta = (3.1, 1.7, 0.2, 0.3, 0.01, 0.02, 0.1, 0.2, 0.3, 0.4)
    geom = (1.0, 1.0, 0.5, 0.5)
    got = vectorised.computed_torque(*x, *e, *dd, (225.0, 150.0), (30.0, 20.0), theta, geom, 9.81)
    want = np.array([adaptive.computed_torque(*map(float, x[:, i]), *map(float, e[:, i]), *map(float, dd[:, i]),
                                              (225.0, 150.0), (30.0, 20.0), theta, geom, 9.81)
                     for i in range(n)]).T
    for k in range(5):
        _close(got[k], want[k], f"computed_torque[{k}]")


def test_vectorised_gamma_is_the_scalar_one():
    t = np.linspace(0.0, 10.0, 101)
    for alpha in (0.0, 0.5):
        got = vectorised.gamma_at(t, 400.0, 300.0, alpha, 650.0)
        want = [adaptive.gamma_at(float(x), 400.0, 300.0, alpha, 650.0) for x in t]
        _close(got, want, f"alpha {alpha}")
    assert math.isclose(vectorised.gamma_at(np.array([100.0]), 400.0, 300.0, 0.5, 650.0)[0], 650.0)
