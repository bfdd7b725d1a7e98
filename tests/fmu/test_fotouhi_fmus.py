"""The built Fotouhi FMUs, run through fmpy's FMI 2.0 C API (not the Python classes).

Oracles: scipy ``solve_ivp`` on the same equations (plant), the model functions (trajectory,
controller), energy conservation, and RK4's fourth-order convergence.
"""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from armcosim.models import adaptive, kinematics, tlrm

pytestmark = pytest.mark.fmu
NAMES = ("TwoLinkArm", "EllipseTrajectory", "AdaptiveComputedTorque")


class Driver:
    """Minimal fmpy driver for one FMU: values by name, log messages kept."""

    def __init__(self, path: Path, name: str = "inst"):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.log = []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(loggingOn=True, callbacks=None)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()

    def set(self, **values):
        for name, value in values.items():
            name = name.replace("__", "[").replace("_I", "]") if "__" in name else name
            kind = self.types[name]
            {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
             "Boolean": self.fmu.setBoolean}[kind]([self.vr[name]], [value])

    def setv(self, mapping):
        for name, value in mapping.items():
            kind = self.types[name]
            {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
             "Boolean": self.fmu.setBoolean}[kind]([self.vr[name]], [value])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def close(self):
        try:
            self.fmu.terminate()
        except FMICallException:
            pass
        self.fmu.freeInstance()


@pytest.fixture
def drivers(fmu_dir):
    made = []

    def make(name):
        d = Driver(fmu_dir / f"{name}.fmu", name=f"{name}_{len(made)}")
        made.append(d)
        return d
    yield make
    for d in made:
        d.close()


@pytest.mark.parametrize("name", NAMES)
def test_model_description_is_standard_clean_and_complete(fmu_dir, name):
    path = fmu_dir / f"{name}.fmu"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    for v in md.modelVariables:
        assert v.description, f"{v.name} has no description"
        if v.type == "Real":
            assert v.unit, f"{v.name} has no unit"
        if v.causality in ("parameter", "input"):
            assert v.start is not None, f"{v.name} has no start value"
    assert md.defaultExperiment is not None


def test_declared_feedthrough_is_the_true_one(fmu_dir):
    md = read_model_description(str(fmu_dir / "TwoLinkArm.fmu"))
    deps = {o.variable.name: sorted(d.name for d in (o.dependencies or [])) for o in md.outputs}
    assert deps["ddphi[1]"] == ["tau[1]", "tau[2]"]
    assert deps["phi[1]"] == [] and deps["ddphi_lag[2]"] == []
    md = read_model_description(str(fmu_dir / "AdaptiveComputedTorque.fmu"))
    deps = {o.variable.name: {d.name for d in (o.dependencies or [])} for o in md.outputs}
    assert "ddphi[1]" not in deps["tau[1]"] and "phi[1]" in deps["tau[1]"]
    assert deps["p_hat[1]"] == set()


def test_build_is_reproducible(fmu_dir, tmp_path):
    root = Path(__file__).resolve().parents[2]
    subprocess.run([sys.executable, str(root / "build_fmus.py"), "--out", str(tmp_path), "--quiet",
                    "--no-validate"], check=True, timeout=600)
    for name in NAMES + ("TwoLinkArmC",):
        assert (tmp_path / f"{name}.fmu").read_bytes() == (fmu_dir / f"{name}.fmu").read_bytes()


def test_plant_matches_scipy_and_conserves_energy(drivers):
    # free motion from a non-equilibrium state, τ = 0, 2 s at h = 1 ms (RK4, global error
    # ~C h^4): agreement with DOP853 (rtol 1e-12) to 1e-9 rad; relative energy drift below 1e-10
    # (measured 2.4e-11)
    arm = tlrm.ArmParameters(m1=1.0, m2=0.5, I1=0.05, I2=0.02)
    d = drivers("TwoLinkArm")
    d.setv({"m1": 1.0, "m2": 0.5, "I1": 0.05, "I2": 0.02, "phi0[1]": 0.3, "phi0[2]": 1.1,
            "dphi0[1]": 0.5, "dphi0[2]": -0.2})
    d.fmu.exitInitializationMode()
    e0 = d.get("energy")[0]
    h, n = 1e-3, 2000
    for k in range(n):
        d.fmu.doStep(k * h, h)
    x = d.get("phi[1]", "phi[2]", "dphi[1]", "dphi[2]")
    p = tlrm.base_parameters(arm)
    sol = solve_ivp(lambda t, y: tlrm.state_derivative(y, 0.0, 0.0, p, arm.g, (0, 0, 0, 0)),
                    (0, n * h), [0.3, 1.1, 0.5, -0.2], method="DOP853", rtol=1e-12, atol=1e-12)
    assert np.allclose(x, sol.y[:, -1], atol=1e-9)
    assert abs(d.get("energy")[0] - e0) < 1e-10 * abs(e0)
    tip = d.get("tip_y", "tip_z")
    assert np.allclose(tip, kinematics.forward_kinematics(x[0], x[1], 1.0, 1.0), atol=1e-15)


def test_plant_rk4_is_fourth_order(drivers):
    # error vs a very fine reference drops ~16x when the sub-step halves
    ref = None
    errs = []
    for n_sub in (64, 1, 2, 4):
        d = drivers("TwoLinkArm")
        d.setv({"phi0[1]": 0.3, "phi0[2]": 1.1, "dphi0[1]": 2.0, "n_substeps": n_sub})
        d.fmu.exitInitializationMode()
        d.setv({"tau[1]": 5.0, "tau[2]": -2.0})
        for k in range(20):
            d.fmu.doStep(k * 0.02, 0.02)
        x = np.array(d.get("phi[1]", "phi[2]", "dphi[1]", "dphi[2]"))
        if ref is None:
            ref = x
        else:
            errs.append(np.abs(x - ref).max())
    ratios = [errs[i] / errs[i + 1] for i in range(2)]
    assert all(12 < r < 20 for r in ratios), ratios


def test_plant_feedthrough_and_lagged_acceleration(drivers):
    d = drivers("TwoLinkArm")
    d.setv({"phi0[1]": 0.2, "phi0[2]": 0.9})
    d.fmu.exitInitializationMode()
    p = tlrm.base_parameters(tlrm.ArmParameters())
    d.setv({"tau[1]": 10.0, "tau[2]": 3.0})
    assert np.allclose(d.get("ddphi[1]", "ddphi[2]"),
                       tlrm.forward_dynamics(0.2, 0.9, 0, 0, 10.0, 3.0, p, 9.81), rtol=1e-14)
    d.fmu.doStep(0.0, 1e-3)
    lag = d.get("ddphi_lag[1]", "ddphi_lag[2]")
    d.setv({"tau[1]": -4.0})
    x = d.get("phi[1]", "phi[2]", "dphi[1]", "dphi[2]")
    assert np.allclose(lag, tlrm.forward_dynamics(*x, 10.0, 3.0, p, 9.81), rtol=1e-13)
    assert np.allclose(d.get("ddphi[1]", "ddphi[2]"), tlrm.forward_dynamics(*x, -4.0, 3.0, p, 9.81), rtol=1e-13)


def test_plant_state_does_not_advance_on_a_non_finite_step(drivers):
    d = drivers("TwoLinkArm")
    d.setv({"phi0[1]": 0.2, "phi0[2]": 0.9})
    d.fmu.exitInitializationMode()
    before = d.get("phi[1]", "phi[2]", "dphi[1]", "dphi[2]")
    d.setv({"tau[1]": float("inf")})
    with pytest.raises(FMICallException):
        d.fmu.doStep(0.0, 1e-3)
    assert d.get("phi[1]", "phi[2]", "dphi[1]", "dphi[2]") == before


def test_payload_is_tunable_mid_run(drivers):
    d = drivers("TwoLinkArm")
    d.setv({"phi0[1]": 0.2, "phi0[2]": 0.9})
    d.fmu.exitInitializationMode()
    a_before = d.get("ddphi[1]", "ddphi[2]")
    d.setv({"m_b": 3.0})
    a_after = d.get("ddphi[1]", "ddphi[2]")
    p3 = tlrm.base_parameters(tlrm.ArmParameters(m_b=3.0))
    assert np.allclose(a_after, tlrm.forward_dynamics(0.2, 0.9, 0, 0, 0, 0, p3, 9.81), rtol=1e-14)
    assert a_after != a_before


def test_trajectory_outputs_are_the_exact_inverse_kinematics(drivers):
    d = drivers("EllipseTrajectory")
    d.fmu.exitInitializationMode()
    names = ("phi_d[1]", "phi_d[2]", "dphi_d[1]", "dphi_d[2]", "ddphi_d[1]", "ddphi_d[2]", "y_d", "z_d")
    h = 0.01
    for k in range(50):
        t = k * h
        expected = kinematics.ellipse_joint_trajectory(t, 0.5, 0.5, 0.5, 0.23, math.pi / 4, 0.5, 1.0, 1.0, 1)
        assert np.allclose(d.get(*names), expected, rtol=1e-15, atol=1e-15)
        d.fmu.doStep(t, h)


def test_unreachable_ellipse_fails_at_initialisation_with_where(fmu_dir):
    path = fmu_dir / "EllipseTrajectory.fmu"
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    messages = []
    import fmpy.fmi2 as F

    def logger(env, inst, status, cat, msg):
        messages.append(msg.decode())
    cb = F.fmi2CallbackFunctions()
    cb.logger = F.fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = F.fmi2CallbackAllocateMemoryTYPE(F.calloc)
    cb.freeMemory = F.fmi2CallbackFreeMemoryTYPE(F.free)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="EllipseTrajectory",
                    instanceName="bad")
    fmu.instantiate(loggingOn=True, callbacks=cb)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["a"]], [1.8])
    with pytest.raises(FMICallException):
        fmu.exitInitializationMode()
    # no freeInstance: pythonfmu 0.7 releases the slave once when an exception escapes and
    # again in fmi2FreeInstance, which corrupts memory (a later crash); leak it, as the master does
    text = " ".join(messages)
    assert "leaves the workspace at t = " in text and "reach [0, 2] m" in text, text


def test_controller_outputs_match_the_model(drivers):
    """Adapter test: the FMU's τ and one update step equal the model functions it wraps
    (through the FMI C API). Its expectations come from ``adaptive`` itself, so it cannot find
    an error in the equations: tests/unit/test_fotouhi_oracles.py checks those."""
    d = drivers("AdaptiveComputedTorque")
    d.fmu.exitInitializationMode()
    u = {"phi[1]": 0.1, "phi[2]": 1.7, "dphi[1]": 0.2, "dphi[2]": -0.1, "ddphi[1]": 0.5,
         "ddphi[2]": -0.3, "phi_d[1]": 0.11, "phi_d[2]": 1.69, "dphi_d[1]": 0.21,
         "dphi_d[2]": -0.12, "ddphi_d[1]": 0.4, "ddphi_d[2]": -0.2}
    d.setv(u)
    theta = (3.0, 1.5) + (0.0,) * 8
    e = (0.01, -0.01)
    de = (0.01, -0.02)
    tau = adaptive.computed_torque(0.1, 1.7, 0.2, -0.1, *e, *de, 0.4, -0.2, (225, 225), (30, 30),
                                   theta, (1, 1, .5, .5), 9.81)
    assert np.allclose(d.get("tau[1]", "tau[2]"), tau[:2], rtol=1e-12)
    h = 1e-3
    d.fmu.doStep(0.0, h)
    psi = 30 / 226
    ef = (de[0] + psi * e[0], de[1] + psi * e[1])
    rates = adaptive.parameter_rate(0.1, 1.7, 0.2, -0.1, 0.5, -0.3, *ef, *tau[2:], (400, 180), (0, 1),
                                    (1, 1, .5, .5), 9.81)
    assert np.allclose(d.get("p_hat[1]", "p_hat[2]"), [3.0 + h * rates[0], 1.5 + h * rates[1]], rtol=1e-13)
    assert d.get("p_hat[3]") == [0.0]


def test_controller_euler_update_uses_gamma_at_the_start_of_the_step(drivers):
    # eq. (34) with α ≠ 0: over [t_k, t_k + h] the estimates advance by h Γ(t_k) Wᵀ M̂⁻¹ e_f.
    # Two controllers with the same held inputs, α = 0 and α = 0.5 (R1 = 300): the first
    # step from t = 0 is identical (Γ(0) = γ0); after it both hold the same θ̂, so the second
    # step from t = h = 1 s differs only by Γ: Δθ̂_α / Δθ̂_0 = 1 + (1 - e^{-α h}) R1 / γ0 exactly
    # (eq. 34 typed here), not 1 + (1 - e^{-2 α h}) R1 / γ0 as Γ(t_{k+1}) would give.
    u = {"phi[1]": 0.1, "phi[2]": 1.7, "dphi[1]": 0.2, "dphi[2]": -0.1, "ddphi[1]": 0.5,
         "ddphi[2]": -0.3, "phi_d[1]": 0.11, "phi_d[2]": 1.69, "dphi_d[1]": 0.21,
         "dphi_d[2]": -0.12, "ddphi_d[1]": 0.4, "ddphi_d[2]": -0.2}
    wide = {"p_low[1]": -1e6, "p_high[1]": 1e6, "p_low[2]": -1e6, "p_high[2]": 1e6,
            "R1[1]": 300.0, "R1[2]": 300.0}
    steps = {}
    for alpha in (0.0, 0.5):
        d = drivers("AdaptiveComputedTorque")
        d.setv({**wide, "alpha": alpha})
        d.fmu.exitInitializationMode()
        d.setv(u)
        p0 = np.array(d.get("p_hat[1]", "p_hat[2]"))
        d.fmu.doStep(0.0, 1.0)
        p1 = np.array(d.get("p_hat[1]", "p_hat[2]"))
        d.setv(u)
        d.fmu.doStep(1.0, 1.0)
        p2 = np.array(d.get("p_hat[1]", "p_hat[2]"))
        steps[alpha] = (p1 - p0, p2 - p1)
    assert np.array_equal(steps[0.0][0], steps[0.5][0])
    assert np.all(np.abs(steps[0.0][1]) > 1e-6)
    ratio = steps[0.5][1] / steps[0.0][1]
    expected = [1.0 + (1.0 - math.exp(-0.5)) * 300.0 / g0 for g0 in (400.0, 180.0)]
    np.testing.assert_allclose(ratio, expected, rtol=1e-12)


def test_fmus_run_in_an_interpreter_without_the_package(run_without_package, fmu_dir, tmp_path):
    # the probe interpreter (no armcosim) must give bit for bit what the same FMUs give here,
    # where their equations are checked against scipy and the model oracles
    from fmpy import simulate_fmu
    runs = {"TwoLinkArm": (dict(stop_time=0.05, output_interval=0.01, start_values={"phi0[2]": 1.0}),
                           ("phi[1]", "phi[2]", "dphi[1]")),
            "EllipseTrajectory": (dict(stop_time=0.01, output_interval=0.005), ("phi_d[1]", "y_d", "ddphi_d[2]")),
            "AdaptiveComputedTorque": (dict(stop_time=0.01, output_interval=0.005), ("tau[1]", "tau[2]", "p_hat[1]"))}
    expected = {}
    for name, (opts, cols) in runs.items():
        r = simulate_fmu(extract(str(fmu_dir / f"{name}.fmu"), unzipdir=str(tmp_path / f"here_{name}")), **opts)
        expected[name] = [float(r[c][-1]) for c in cols]
    assert expected["TwoLinkArm"][1] != 1.0 and expected["AdaptiveComputedTorque"][0] != 0.0
    run_without_package(f'''
        runs, expected = {runs!r}, {expected!r}
        for name, (opts, cols) in runs.items():
            r = simulate_fmu(extract(folder + "/" + name + ".fmu", unzipdir=work + "/" + name), **opts)
            got = [float(r[c][-1]) for c in cols]
            assert got == expected[name], (name, got, expected[name])
    ''')


def test_outputs_in_initialisation_mode_are_the_initial_values(drivers):
    # FMI 2.0: a host may read outputs before exitInitializationMode (Ecos, libcosim do, to
    # compute the first torque); they must already be the values at the start time
    d = drivers("TwoLinkArm")
    d.setv({"phi0[1]": 0.2, "phi0[2]": 0.9, "dphi0[1]": 0.1, "tau[1]": 5.0})
    assert d.get("phi[1]", "phi[2]", "dphi[1]", "dphi[2]") == [0.2, 0.9, 0.1, 0.0]
    p = tlrm.base_parameters(tlrm.ArmParameters())
    acc = tlrm.forward_dynamics(0.2, 0.9, 0.1, 0.0, 5.0, 0.0, p, 9.81)
    assert np.allclose(d.get("ddphi[1]", "ddphi[2]"), acc, rtol=1e-15)
    assert np.allclose(d.get("ddphi_lag[1]", "ddphi_lag[2]"), acc, rtol=1e-15)
    assert np.allclose(d.get("tip_y", "tip_z"), kinematics.forward_kinematics(0.2, 0.9, 1, 1), rtol=1e-15)
    t = drivers("EllipseTrajectory")
    t.setv({"a": 0.4})
    expected = kinematics.ellipse_joint_trajectory(0.0, 0.5, 0.5, 0.4, 0.23, math.pi / 4, 0.5, 1.0, 1.0, 1)
    assert np.allclose(t.get("phi_d[1]", "phi_d[2]", "dphi_d[1]", "dphi_d[2]", "ddphi_d[1]", "ddphi_d[2]",
                             "y_d", "z_d"), expected, rtol=1e-15, atol=1e-15)


@pytest.mark.parametrize("psi", [(0.4, 0.0), (0.0, 0.25), (0.4, 0.25)])
def test_controller_filtered_error_uses_each_joints_own_psi(drivers, psi):
    """e_f,j = ė_j + ψ_j e_j (eq. 14) with ψ_j the given one, or kv_j/(1 + kp_j) (eq. 29)
    where none is given (0), joint by joint; the joints get different gains too, so a mix-up
    of the joints shows. Oracle: the two equations typed here. e_x (eq. 17, Ω of eq. 30) is
    checked with the same ψ: (kp + ψ kv) e² + 2ψ e ė + ė² summed over the joints.
    Tolerance 1e-14 relative: a handful of roundings."""
    kp, kv = (225.0, 150.0), (30.0, 22.0)
    d = drivers("AdaptiveComputedTorque")
    d.setv({"kp[1]": kp[0], "kp[2]": kp[1], "kv[1]": kv[0], "kv[2]": kv[1], "psi[1]": psi[0], "psi[2]": psi[1]})
    d.fmu.exitInitializationMode()
    u = {"phi[1]": 0.1, "phi[2]": 1.7, "dphi[1]": 0.2, "dphi[2]": -0.1, "phi_d[1]": 0.13, "phi_d[2]": 1.66,
         "dphi_d[1]": 0.25, "dphi_d[2]": -0.16}
    d.setv(u)
    e = (u["phi_d[1]"] - u["phi[1]"], u["phi_d[2]"] - u["phi[2]"])
    de = (u["dphi_d[1]"] - u["dphi[1]"], u["dphi_d[2]"] - u["dphi[2]"])
    used = [psi[j] if psi[j] > 0.0 else kv[j] / (1.0 + kp[j]) for j in (0, 1)]
    ef = d.get("e_f[1]", "e_f[2]")
    for j in (0, 1):
        assert ef[j] == pytest.approx(de[j] + used[j] * e[j], rel=1e-14), f"joint {j + 1}"
    ex = sum((kp[j] + used[j] * kv[j]) * e[j] ** 2 + 2 * used[j] * e[j] * de[j] + de[j] ** 2 for j in (0, 1))
    assert d.get("e_x")[0] == pytest.approx(ex, rel=1e-13)
