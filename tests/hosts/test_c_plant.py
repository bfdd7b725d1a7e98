"""The hand-written C plant ``TwoLinkArmC`` against the pythonfmu plant ``TwoLinkArm``.

Why 1e-12 relative is achievable (and in fact the results are bit-identical): both plants
evaluate the same IEEE-754 double operations in the same order (``two_link_arm.c`` is
written in Python's left-to-right association order, built with ``-ffp-contract=off`` and
without ``-ffast-math``), Python floats are C doubles, and ``math.cos``/``math.sin`` call
the same libm as the C code. The tolerance is kept at 1e-12 relative as the brief states;
a looser one would hide an operation-order slip, which shows up at ~1e-16 and grows.
"""
from __future__ import annotations

import subprocess
import sys
import time
import zipfile
from xml.etree import ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

import armcosim

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "fotouhi_case1.toml"
CPLANT = ROOT / "scenarios" / "fotouhi_case1_cplant.toml"
RTOL = 1e-12


def test_fmpy_validate_is_clean(fmu_dir):
    assert list(validate_fmu(str(fmu_dir / "TwoLinkArmC.fmu"))) == []


def test_is_a_source_fmu(fmu_dir):
    md = read_model_description(str(fmu_dir / "TwoLinkArmC.fmu"))
    with zipfile.ZipFile(fmu_dir / "TwoLinkArmC.fmu") as z:
        names = z.namelist()
    with zipfile.ZipFile(fmu_dir / "TwoLinkArmC.fmu") as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    assert [f.get("name") for f in root.iterfind("CoSimulation/SourceFiles/File")] == ["two_link_arm.c"]
    assert {"sources/two_link_arm.c", "sources/model_guid.h", "binaries/linux64/TwoLinkArmC.so"} <= set(names)
    assert md.modelName == "TwoLinkArmC" and md.coSimulation.modelIdentifier == "TwoLinkArmC"


def test_interface_is_the_python_plants(fmu_dir):
    """Same names, value references, causalities, variabilities, types, units, starts, bounds
    and output dependencies: a drop-in replacement."""
    py = read_model_description(str(fmu_dir / "TwoLinkArm.fmu"))
    c = read_model_description(str(fmu_dir / "TwoLinkArmC.fmu"))

    def table(md):
        return [(v.name, v.valueReference, v.causality, v.variability, v.type, v.unit,
                 None if v.start is None else float(v.start), None if v.min is None else float(v.min))
                for v in md.modelVariables]

    assert table(c) == table(py)

    def deps(md):
        return {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}

    assert deps(c) == deps(py)
    assert deps(c)["ddphi[1]"] == ["tau[1]", "tau[2]"] and deps(c)["ddphi_lag[1]"] == []


def test_swap_is_one_changed_line():
    a, b = CASE1.read_text().splitlines(), CPLANT.read_text().splitlines()
    changed = [(x, y) for x, y in zip(a, b) if x != y]
    assert len(a) == len(b) and changed == [('fmu = "TwoLinkArm.fmu"', 'fmu = "TwoLinkArmC.fmu"')]


@pytest.fixture(scope="module")
def swap_runs(fmu_dir):
    out = {}
    for path in (CASE1, CPLANT):
        t0 = time.perf_counter()
        result = armcosim.run_scenario(path, fmu_path=[fmu_dir], progress=False)
        out[path.name] = (result, time.perf_counter() - t0)
    return out


@pytest.mark.integration
def test_swap_gives_the_same_results(swap_runs):
    (a, _), (b, _) = swap_runs[CASE1.name], swap_runs[CPLANT.name]
    names = [n for n in a.data.dtype.names if n != "time"]
    assert names == [n for n in b.data.dtype.names if n != "time"]
    worst = {}
    for n in names:
        x, y = a.data[n], b.data[n]
        if n.startswith("plant.ddphi_lag"):
            # t_0 only: the pythonfmu plant reports ddphi_lag = 0 in initialisation mode and
            # sets it in exitInitializationMode from the torque it holds then (known defect,
            # see tests/hosts/test_hosts.py); case 1 does not connect ddphi_lag.
            x, y = x[1:], y[1:]
        scale = max(float(np.max(np.abs(x))), 1e-300)
        worst[n] = float(np.max(np.abs(x - y))) / scale
    bad = {n: d for n, d in worst.items() if d > RTOL}
    assert not bad, f"C vs Python plant, relative differences above {RTOL:g}: {bad}"


class _Logged:
    """fmpy instance of one FMU with its log messages collected."""

    def __init__(self, path: Path):
        from fmpy import fmi2
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []

        def logger(env, name, status, category, message):
            self.messages.append((status, message.decode()))

        cb = fmi2.fmi2CallbackFunctions()
        cb.logger = fmi2.fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2.defaultCallbacks.allocateMemory
        cb.freeMemory = fmi2.defaultCallbacks.freeMemory
        self._callbacks = cb
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="c")
        self.fmu.instantiate(callbacks=cb, loggingOn=True)


def test_failed_step_returns_error_with_message_and_keeps_state(fmu_dir):
    inst = _Logged(fmu_dir / "TwoLinkArmC.fmu")
    f, vr = inst.fmu, inst.vr
    f.setupExperiment(startTime=0.0)
    f.setReal([vr["phi0[1]"], vr["phi0[2]"]], [-0.137, 1.84])
    f.enterInitializationMode()
    f.exitInitializationMode()
    f.doStep(0.0, 1e-3)
    before = f.getReal([vr["phi[1]"], vr["phi[2]"], vr["dphi[1]"], vr["dphi[2]"]])
    f.setReal([vr["tau[1]"]], [1e308])
    with pytest.raises(FMICallException) as err:
        f.doStep(1e-3, 1e-3)
    assert err.value.status == 3        # fmi2Error
    assert any(s == 3 and "step from t = 0.001 s failed: non-finite state" in m for s, m in inst.messages), \
        inst.messages
    assert f.getReal([vr["phi[1]"], vr["phi[2]"], vr["dphi[1]"], vr["dphi[2]"]]) == before
    f.freeInstance()


def test_singular_inertia_fails_initialisation_with_message(fmu_dir):
    inst = _Logged(fmu_dir / "TwoLinkArmC.fmu")
    f, vr = inst.fmu, inst.vr
    f.setupExperiment(startTime=0.0)
    f.setReal([vr["m_a"], vr["m_b"]], [0.0, 0.0])
    f.enterInitializationMode()
    with pytest.raises(FMICallException):
        f.exitInitializationMode()
    assert any("singular or indefinite" in m for _, m in inst.messages), inst.messages
    f.freeInstance()


def test_sources_compile_into_an_identical_fmu(fmu_dir, tmp_path):
    """What an importer of the source FMU does: compile sources/ against the FMI headers
    (here fmpy's) and load the result; it must step exactly like the shipped binary."""
    import fmpy
    src = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu_dir / "TwoLinkArmC.fmu") as z:
        z.extractall(src)
    so = src / "binaries" / "linux64" / "TwoLinkArmC.so"
    so.unlink()
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", "-ffp-contract=off", f"-I{headers}", f"-I{src / 'sources'}",
                    str(src / "sources" / "two_link_arm.c"), "-o", str(so), "-lm"], check=True)
    results = []
    for unzip in (extract(str(fmu_dir / "TwoLinkArmC.fmu")), str(src)):
        md = read_model_description(str(fmu_dir / "TwoLinkArmC.fmu"))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="TwoLinkArmC", instanceName="s")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.setReal([vr["phi0[2]"], vr["tau[1]"]], [1.2, 15.0])
        f.enterInitializationMode()
        f.exitInitializationMode()
        for k in range(200):
            f.doStep(k * 1e-3, 1e-3)
        results.append(f.getReal([vr["phi[1]"], vr["phi[2]"], vr["energy"], vr["ddphi[1]"]]))
        f.terminate()
        f.freeInstance()
    assert results[0] == results[1]


def test_runs_from_a_bare_interpreter(fmu_dir, tmp_path):
    """No armcosim and no environment: the C plant loads in any process through fmpy and
    gives, bit for bit, the free motion of the pythonfmu plant run here (that plant is
    checked against scipy and energy conservation in tests/fmu)."""
    from fmpy import simulate_fmu
    opts = dict(stop_time=0.1, step_size=1e-3, output_interval=1e-3, start_values={"phi0[2]": 1.0})
    code = (f"from fmpy import simulate_fmu; r = simulate_fmu({str(fmu_dir / 'TwoLinkArmC.fmu')!r}, **{opts!r}); "
            "print(repr(float(r['phi[1]'][-1])), repr(float(r['phi[2]'][-1])), len(r))")
    proc = subprocess.run([sys.executable, "-I", "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    # extracted to a folder that outlives this process's instances (see tests/conftest.py)
    py = simulate_fmu(extract(str(fmu_dir / "TwoLinkArm.fmu"), unzipdir=str(tmp_path / "py")), **opts)
    phi1, phi2, n = proc.stdout.split()[-3:]
    assert (float(phi1), float(phi2), int(n)) == (float(py["phi[1]"][-1]), float(py["phi[2]"][-1]), len(py))
    assert abs(float(phi2) - 1.0) > 1e-3          # it did move (0.1 s of free fall)
