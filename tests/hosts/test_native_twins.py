"""The hand-written C twins ``EllipseTrajectoryC`` and ``AdaptiveComputedTorqueC`` against the
pythonfmu blocks ``EllipseTrajectory`` and ``AdaptiveComputedTorque``, run through the built
.fmu files (fmpy's FMI C API and our master).

Tolerance: bit-identical (``np.array_equal``), not 1e-12. Why that is achievable: the C files
evaluate every IEEE-754 double operation of ``armcosim.models`` (kinematics, adaptive, gains,
tlrm) in Python's association order, built with ``-ffp-contract=off`` and without
``-ffast-math``; Python floats are C doubles; ``math.cos/sin/acos/atan2/sqrt/exp`` and
``float ** 2`` call the same libm functions as the C code (``pow`` through a pointer, so gcc
cannot fold ``pow(x, 2.0)`` into ``x * x``: glibc's pow is not correctly rounded and that
folding moved e_Phi by 1e-21 at 9 of 12 567 points before it was fixed). The one function
that is not the same is ``hypot`` in the reachability check at initialisation (Python has
its own algorithm, both within 1 ulp); it only decides a 1e-6 m margin and produces no
output. Any slip in operation order shows up here as a difference of an ulp or more.
"""
from __future__ import annotations

import math
import os
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from subproc import report
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

import armcosim

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
NATIVE = SCENARIOS / "fotouhi_case1_native.toml"
TWINS = {"EllipseTrajectory": "EllipseTrajectoryC", "AdaptiveComputedTorque": "AdaptiveComputedTorqueC",
         "TwoLinkArm": "TwoLinkArmC"}
CASES = ("fotouhi_case1", "fotouhi_case2", "fotouhi_case3", "fotouhi_case4a", "fotouhi_case4b",
         "fotouhi_case5")


def native_text(text: str) -> str:
    for py, c in TWINS.items():
        assert text.count(f'fmu = "{py}.fmu"') == 1, py
        text = text.replace(f'fmu = "{py}.fmu"', f'fmu = "{c}.fmu"')
    return text


# ------------------------------------------------------------------------------ interface

@pytest.mark.parametrize("model", ["EllipseTrajectoryC", "AdaptiveComputedTorqueC"])
def test_fmpy_validate_is_clean(fmu_dir, model):
    assert list(validate_fmu(str(fmu_dir / f"{model}.fmu"))) == []


def _table(md):
    def start(v):
        if v.start is None:
            return None
        return {"Real": float, "Integer": int, "Boolean": lambda s: str(s).lower() in ("true", "1")}[v.type](v.start)
    return [(v.name, v.valueReference, v.causality, v.variability, v.type, v.unit, v.description, start(v),
             None if v.min is None else float(v.min), None if v.max is None else float(v.max))
            for v in md.modelVariables]


@pytest.mark.parametrize("py", ["EllipseTrajectory", "AdaptiveComputedTorque"])
def test_interface_is_the_python_blocks(fmu_dir, py):
    """Same names, value references, causalities, variabilities, types, units, descriptions,
    starts, bounds, output dependencies and initial unknowns: a drop-in replacement."""
    a = read_model_description(str(fmu_dir / f"{py}.fmu"))
    b = read_model_description(str(fmu_dir / f"{TWINS[py]}.fmu"))
    assert _table(b) == _table(a)

    def deps(unknowns):
        return {u.variable.name: sorted(d.name for d in u.dependencies) for u in unknowns}
    assert deps(b.outputs) == deps(a.outputs)
    assert deps(b.initialUnknowns) == deps(a.initialUnknowns)
    assert b.coSimulation.canGetAndSetFMUstate and b.coSimulation.canSerializeFMUstate


def test_native_scenario_is_case1_with_three_fmu_lines_changed():
    case1 = (SCENARIOS / "fotouhi_case1.toml").read_text()
    assert NATIVE.read_text() == native_text(case1)


@pytest.mark.parametrize("model", ["EllipseTrajectoryC", "AdaptiveComputedTorqueC"])
def test_source_fmu_compiles_from_its_own_sources(fmu_dir, model, tmp_path):
    """What another tool does with a source FMU: compile sources/ (listed C files, with the
    shipped headers) into a library that exports the FMI 2.0 functions."""
    with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
        z.extractall(tmp_path)
    from xml.etree import ElementTree as ET
    root = ET.parse(tmp_path / "modelDescription.xml").getroot()
    files = [tmp_path / "sources" / f.get("name") for f in root.iterfind("CoSimulation/SourceFiles/File")]
    assert files and (tmp_path / "sources" / "fmi2_common.h").is_file()
    import fmpy
    lib = tmp_path / "rebuilt.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off",
                    f"-I{Path(fmpy.__file__).parent / 'c-code'}", f"-I{tmp_path / 'sources'}",
                    *map(str, files), "-o", str(lib), "-lm"], check=True, capture_output=True)
    syms = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True).stdout
    assert "fmi2DoStep" in syms and "fmi2GetReal" in syms and "fmi2SerializeFMUstate" in syms


# ------------------------------------------------------------------------------ through fmpy

class Pair:
    """The Python block and its C twin, instantiated side by side through fmpy."""

    def __init__(self, fmu_dir: Path, py: str, tmp: Path):
        self.slaves = []
        self.md = read_model_description(str(fmu_dir / f"{py}.fmu"))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.type = {v.name: v.type for v in self.md.modelVariables}
        for model in (py, TWINS[py]):
            md = read_model_description(str(fmu_dir / f"{model}.fmu"))
            s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_dir / f"{model}.fmu"), str(tmp / model)),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=model)
            s.instantiate()
            self.slaves.append(s)
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]

    def set_named(self, values: dict):
        for s in self.slaves:
            for name, value in values.items():
                t = self.type[name]
                {"Real": s.setReal, "Integer": s.setInteger, "Boolean": s.setBoolean}[t]([self.vr[name]], [value])

    def get(self) -> tuple[np.ndarray, np.ndarray]:
        vrs = [self.vr[n] for n in self.outputs]
        return tuple(np.array(s.getReal(vrs)) for s in self.slaves)

    def each(self, fn):
        for s in self.slaves:
            fn(s)

    def close(self):
        for s in self.slaves:
            try:
                s.terminate()
            except FMICallException:
                pass
            s.freeInstance()


def _assert_same(a, b, names, what):
    bad = [(n, x, y) for n, x, y in zip(names, a, b) if not (x == y or (np.isnan(x) and np.isnan(y)))]
    assert not bad, f"{what}: C twin differs from the Python block: {bad[:4]}"


CONTROLLER_OPTIONS = {
    # every option the Python controller has: given psi, Gamma(t) with R1 and saturation,
    # other estimated slots (m1, I2, fv1, fc2) with their own bounds, a reset margin that
    # the bounds below make the update law hit, other geometry and g
    "psi[1]": 0.4, "kp[2]": 150.0, "kv[2]": 22.0, "l1": 0.9, "lc2": 0.45, "g": 9.7,
    "alpha": 0.8, "delta": 0.05,
    "estimate[3]": True, "estimate[6]": True, "estimate[7]": True, "estimate[10]": True,
    "p_hat0[1]": 3.4, "p_hat0[3]": 0.5, "p_hat0[6]": 0.02, "p_hat0[7]": 0.1, "p_hat0[10]": 0.2,
    "p_low[1]": 3.3, "p_high[1]": 3.5, "p_low[2]": 1.45, "p_high[2]": 1.55,
    "p_high[3]": 2.0, "p_high[6]": 0.5, "p_high[7]": 1.0, "p_high[10]": 1.0,
    "R1[1]": 300.0, "R1[2]": 90.0, "R1[6]": 50.0, "gamma_max[1]": 550.0, "gamma_max[2]": 230.0,
    "gamma0[3]": 20.0, "gamma0[6]": 5.0, "gamma0[7]": 10.0, "gamma0[10]": 10.0,
    "p_true[3]": 0.7, "p_true[6]": 0.03,
}


def test_controller_every_option_bit_identical(fmu_dir, tmp_path):
    """Both controllers fed the same 3000 steps of inputs (a noisy arm near the ellipse,
    measured accelerations included), every output compared at every step, with resets
    happening and p_true changed mid-run (tunable)."""
    p = Pair(fmu_dir, "AdaptiveComputedTorque", tmp_path)
    rng = np.random.default_rng(17)
    try:
        p.set_named(CONTROLLER_OPTIONS)
        p.each(lambda s: s.setupExperiment(startTime=0.0))
        p.each(lambda s: s.enterInitializationMode())
        names = [f"{n}[{j}]" for n in ("phi", "dphi", "ddphi", "phi_d", "dphi_d", "ddphi_d") for j in (1, 2)]

        def inputs(t):
            base = np.array([-0.14 + 0.3 * np.sin(0.5 * t), 1.85 - 0.2 * np.cos(0.5 * t), 0.15 * np.cos(0.5 * t),
                             0.1 * np.sin(0.5 * t), -0.07 * np.sin(0.5 * t), 0.05 * np.cos(0.5 * t)])
            meas = base + rng.normal(0.0, 0.02, 6)
            meas[3] = 0.0 if rng.random() < 0.05 else meas[3]      # sign(0) of Coulomb friction
            return dict(zip(names, np.concatenate([meas, base]).tolist()))

        p.set_named(inputs(0.0))
        a, b = p.get()
        _assert_same(a, b, p.outputs, "initialisation mode")
        p.each(lambda s: s.exitInitializationMode())
        h = 1e-3
        resets = 0.0
        for k in range(3000):
            t = k * h
            p.set_named(inputs(t))
            a, b = p.get()
            _assert_same(a, b, p.outputs, f"t = {t:.3f} s")
            if k == 1500:
                p.set_named({"p_true[1]": 3.45})
            p.each(lambda s: s.doStep(currentCommunicationPoint=t, communicationStepSize=h))
            resets = a[p.outputs.index("resets")]
        a, b = p.get()
        _assert_same(a, b, p.outputs, "end")
        assert resets > 0, "the bounds were meant to make resets happen"
        assert a[p.outputs.index("gamma[1]")] == 550.0       # saturated Gamma(t)
    finally:
        p.close()


@pytest.mark.parametrize("params", [
    {},
    {"elbow": -1, "y0": 0.4, "z0": 0.6, "a": 0.3, "b": 0.2, "theta": -0.3, "omega": 1.3, "l1": 0.9, "l2": 0.8},
    {"omega": 0.0, "a": 0.2},
])
def test_trajectory_bit_identical(fmu_dir, tmp_path, params):
    p = Pair(fmu_dir, "EllipseTrajectory", tmp_path)
    try:
        p.set_named(params)
        p.each(lambda s: s.setupExperiment(startTime=0.25))
        p.each(lambda s: s.enterInitializationMode())
        a, b = p.get()
        _assert_same(a, b, p.outputs, "initialisation mode")
        p.each(lambda s: s.exitInitializationMode())
        t, h = 0.25, 1e-3
        for k in range(5000):
            a, b = p.get()
            _assert_same(a, b, p.outputs, f"t = {t}")
            p.each(lambda s: s.doStep(currentCommunicationPoint=t, communicationStepSize=h))
            t += h
    finally:
        p.close()


def _instance(fmu_dir, tmp_path, model, name):
    """An instantiated fmpy slave of the built ``model``, its value references by name and its
    modelDescription."""
    md = read_model_description(str(fmu_dir / f"{model}.fmu"))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_dir / f"{model}.fmu"), str(tmp_path / name)),
                  modelIdentifier=model, instanceName=name)
    s.instantiate()
    return s, {v.name: v.valueReference for v in md.modelVariables}, md


@pytest.mark.parametrize("model, values", [
    ("EllipseTrajectoryC", {"a": 1.8}),                            # the ellipse leaves the workspace
    ("AdaptiveComputedTorqueC", {"p_low[1]": 5.0, "p_high[1]": 4.0}),  # p_low > p_high
])
def test_bad_parameters_fail_at_initialisation(fmu_dir, tmp_path, model, values):
    s, vr, _ = _instance(fmu_dir, tmp_path, model, "bad")
    s.setReal([vr[k] for k in values], list(values.values()))
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.exitInitializationMode()
    s.freeInstance()


def test_controller_fmu_state_round_trip(fmu_dir, tmp_path):
    """Get, serialise, step on, restore from the bytes: the re-run steps are bit-identical."""
    s, vr, md = _instance(fmu_dir, tmp_path, "AdaptiveComputedTorqueC", "ctl")
    s.setReal([vr["alpha"], vr["R1[1]"]], [0.5, 100.0])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    ins = [vr[f"{n}[{j}]"] for n in ("phi", "dphi", "ddphi", "phi_d") for j in (1, 2)]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]

    def run(t0, n):
        rows = []
        for k in range(n):
            t = t0 + k * 1e-3
            s.setReal(ins, [0.1 * np.sin(t), 1.0, 0.2, -0.1, 0.5, 0.3, 0.1 * np.sin(t) + 0.01, 1.02])
            s.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3)
            rows.append(s.getReal(outs))
        return np.array(rows)

    run(0.0, 100)
    blob = s.serializeFMUstate(s.getFMUstate())
    first = run(0.1, 200)
    state = s.deSerializeFMUstate(blob)
    s.setFMUstate(state)
    again = run(0.1, 200)
    s.freeFMUstate(state)
    s.terminate()
    s.freeInstance()
    assert np.array_equal(first, again)


# ------------------------------------------------------------------------------ Fotouhi cases

@pytest.mark.integration
@pytest.mark.parametrize("case", CASES)
def test_fotouhi_case_all_native_bit_identical(case, fmu_dir, tmp_path):
    """Each Fotouhi case with the three Python FMUs and with the three C twins, through our
    master: every recorded column bit-identical at every communication point."""
    src = SCENARIOS / f"{case}.toml"
    native = tmp_path / f"{case}_native.toml"
    native.write_text(native_text(src.read_text()))
    a = armcosim.run_scenario(src, fmu_path=[fmu_dir], progress=False)
    b = armcosim.run_scenario(native, fmu_path=[fmu_dir], progress=False)
    names = list(a.data.dtype.names)
    assert names == list(b.data.dtype.names)
    bad = {}
    for n in names:
        x, y = np.asarray(a.data[n]), np.asarray(b.data[n])
        if not np.array_equal(x, y):
            i = np.flatnonzero(x != y)
            bad[n] = (len(i), float(i[0]) * 1e-3, float(np.max(np.abs(x - y))))
    assert not bad, f"{case}: columns that differ (count, first time s, max |diff|): {bad}"


@pytest.mark.integration
@pytest.mark.extra("hosts", "ecospy", "tbb")
def test_native_case1_runs_in_the_ecos_binary_without_python(fmu_dir, tmp_path):
    """scenarios/fotouhi_case1_native.toml exported as SSP and run by the ``ecos`` binary with
    no Python in its environment (no LD_PRELOAD, PYTHONHOME, PYTHONPATH), against our master
    stepping the same system the hosts' way (sampled Jacobi); tolerance 1e-6 absolute, the
    6 decimals the ecos CSV prints."""
    import hostlib
    from armcosim.master.ssp_export import export_ssp

    ssp = export_ssp(NATIVE, tmp_path / "case1_native.ssp", fmu_path=[fmu_dir])
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
    system = hostlib.system_of(NATIVE, fmu_dir)
    run, proc = hostlib.run_ecos_binary(ssp, tmp_path, stop=system.experiment.stop, step=system.experiment.step,
                                        env=env)
    assert proc.returncode == 0, report(proc)
    ref = hostlib.run_master_sampled_jacobi(system)
    for nm in hostlib.ESTIMATES:
        m = min(len(run[nm]), len(ref[nm]))
        assert m > 12000
        assert float(np.max(np.abs(run[nm][:m] - ref[nm][:m]))) <= 1e-6, nm


CONTROLLER_INPUTS = [f"{n}[{j}]" for n in ("phi", "dphi", "ddphi", "phi_d", "dphi_d", "ddphi_d") for j in (1, 2)]


@pytest.mark.parametrize("when", ["initialisation mode", "after a step"])
def test_controller_outputs_follow_every_single_input_change(fmu_dir, tmp_path, when):
    """The C controller caches its outputs between calls. After every possible single input
    change (each of the 12 inputs alone, the others held) the outputs read must be those of
    a fresh evaluation: the Python block (no shared code with the C cache) is the oracle, and
    each change also must move the outputs it feeds (so a stale cache cannot pass by the
    values happening to agree). A step after each change checks the update law saw it too."""
    p = Pair(fmu_dir, "AdaptiveComputedTorque", tmp_path)
    base = dict(zip(CONTROLLER_INPUTS, [-0.12, 1.83, 0.09, -0.04, 0.3, -0.2,
                                        -0.10, 1.86, 0.11, -0.02, 0.05, 0.07]))
    try:
        # both joints' psi differ (a mix-up shows); a slot not estimated has p_true != p_hat0
        # (e_Phi must skip it, eq. 17 sums the estimated entries only)
        p.set_named({"psi[2]": 0.3, "p_true[4]": 0.5})
        p.each(lambda s: s.setupExperiment(startTime=0.0))
        p.each(lambda s: s.enterInitializationMode())
        p.set_named(base)
        if when == "after a step":
            p.each(lambda s: s.exitInitializationMode())
            p.each(lambda s: s.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3))
        t = 1e-3 if when == "after a step" else 0.0
        for name in CONTROLLER_INPUTS:
            before, _ = p.get()                        # fills the C block's cache
            p.set_named({name: base[name] + 0.0625})
            a, b = p.get()
            _assert_same(a, b, p.outputs, f"{when}: after setting only {name}")
            if not name.startswith("ddphi["):          # the measured acceleration feeds only the update
                assert not np.array_equal(a, before), f"{name} changed nothing"
            if when == "after a step":
                p.each(lambda s: s.doStep(currentCommunicationPoint=t, communicationStepSize=1e-3))
                t += 1e-3
                a, b = p.get()
                _assert_same(a, b, p.outputs, f"step after setting only {name}")
            p.set_named({name: base[name]})
    finally:
        p.close()


def _band_circle(delta: float, between: bool) -> dict:
    """A circle (a = b = 0.6 m) centred 1.2 m from the shoulder, so its largest distance from
    the shoulder is exactly 1.8 m, at the angle beta = 0.7 rad of its centre; the reach
    l1 + l2 is set to 1.8 m + 1e-6 m - delta, i.e. the circle comes delta into the 1e-6 m margin
    band (delta < 0: it stays outside the band). ``between``: the circle's phase puts the
    farthest point half-way between two of the 4096 samples of the check (there the sampled
    distance is 1.2e-7 m short of the true maximum: |c| R (pi/4096)^2 / (2 r))."""
    beta = 0.7
    return {"y0": 1.2 * math.cos(beta), "z0": 1.2 * math.sin(beta), "a": 0.6, "b": 0.6,
            "theta": beta - (math.pi / 4096 if between else 0.0), "omega": 1.0,
            "l1": 1.0, "l2": 0.8 + 1e-6 - delta}


@pytest.mark.parametrize("delta, between, refused", [
    (0.5e-6, False, True),      # a sampled point 0.5 um inside the band
    (5e-8, True, True),         # only the point between two samples is in the band (by 50 nm)
    (-5e-8, True, False),       # 50 nm short of the band: reachable
])
def test_trajectory_margin_band_is_refused_by_both_twins(fmu_dir, tmp_path, delta, between, refused):
    """The reachability check keeps 1e-6 m from the workspace boundary, also between its
    samples (the extremes are refined). Oracle: the circle's closed-form largest distance,
    |c| + R = 1.8 m (see _band_circle), against the reach written into l2."""
    p = Pair(fmu_dir, "EllipseTrajectory", tmp_path)
    try:
        p.set_named(_band_circle(delta, between))
        p.each(lambda s: s.setupExperiment(startTime=0.0))
        p.each(lambda s: s.enterInitializationMode())
        for s in p.slaves:
            if refused:
                with pytest.raises(FMICallException):
                    s.exitInitializationMode()
            else:
                s.exitInitializationMode()
    finally:
        p.close()


@pytest.mark.parametrize("elbow", [0, 2, -2])
def test_trajectory_refuses_an_elbow_other_than_plus_or_minus_one(fmu_dir, tmp_path, elbow):
    """elbow is +1 or -1 (the two branches of the inverse kinematics); anything else fails
    exitInitializationMode in both twins, whatever the path."""
    p = Pair(fmu_dir, "EllipseTrajectory", tmp_path)
    try:
        p.set_named({"elbow": elbow})
        p.each(lambda s: s.setupExperiment(startTime=0.0))
        p.each(lambda s: s.enterInitializationMode())
        for s in p.slaves:
            with pytest.raises(FMICallException):
                s.exitInitializationMode()
    finally:
        p.close()

