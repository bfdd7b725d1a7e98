"""The loader's fast path into the pythonfmu slaves (issue 29) changes no result: with it and
with pythonfmu's own path (``ARMCOSIM_FMU_FASTPATH=0``) the FMUs give the same numbers, bit for
bit, the same statuses and the same log messages.

The oracle is the FMU itself with the fast path off: every call then goes through pythonfmu into
the slave, as before the fast path existed. Both runs use the built ``.fmu`` files (the fast path
lives in their loader), through our master and through fmpy's FMI C API, and each checks that
the fast path really was taken (or not): a fast path that silently failed to attach would make
the comparison empty.
"""
from __future__ import annotations

import ctypes
import gc
import itertools
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
ENV = "ARMCOSIM_FMU_FASTPATH"
_SERIAL = itertools.count()

pytestmark = pytest.mark.fmu


class _Env:
    """``ARMCOSIM_FMU_FASTPATH`` set to ``value`` (None: unset) inside the block (the loader reads
    it at each instantiation)."""

    def __init__(self, value):
        self.value = value

    def __enter__(self):
        self.old = os.environ.get(ENV)
        if self.value is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = self.value

    def __exit__(self, *exc):
        if self.old is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = self.old


def _slaves():
    """The pythonfmu slave instances alive in this process."""
    pythonfmu = sys.modules.get("pythonfmu")
    if pythonfmu is None:
        return []
    gc.collect()
    return [o for o in gc.get_objects() if isinstance(o, pythonfmu.Fmi2Slave)]


def _fast(slave) -> bool:
    return bool(slave.__dict__.get("_armcosim_fast_path"))


def _run(scenario: Path, fmu_dir: Path, fast: bool):
    """(result, {instance name: fast path taken}) of one run of ``scenario`` through our master."""
    from armcosim.master import Execution, check_scenario

    with _Env(None if fast else "0"):
        system = check_scenario(scenario, fmu_path=[fmu_dir])
        with Execution(system, progress=False) as ex:
            result = ex.run()
            taken = {s.instance_name: _fast(s) for s in _slaves() if hasattr(s, "fmu_meta")}
    return result, taken


@pytest.mark.parametrize("scenario", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_scenario_is_bit_identical_with_and_without_the_fast_path(scenario, fmu_dir):
    slow, taken_off = _run(scenario, fmu_dir, fast=False)
    fast, taken_on = _run(scenario, fmu_dir, fast=True)
    python_blocks = [name for name, c in fast.metadata["components"].items()
                     if str(c.get("generationTool", "")).startswith("PythonFMU")]
    assert not any(taken_off.values()), f"{ENV}=0 left the fast path on: {taken_off}"
    assert all(taken_on.get(name) for name in python_blocks), (python_blocks, taken_on)
    assert slow.data.dtype == fast.data.dtype
    for column in slow.data.dtype.names:
        a, b = slow.data[column], fast.data[column]
        assert a.tobytes() == b.tobytes(), (
            f"{scenario.name}: {column} differs with the fast path, first at row "
            f"{int(np.flatnonzero(a.view(np.uint64) != b.view(np.uint64))[0])}")
    assert slow.metadata["status"] == fast.metadata["status"]
    assert slow.metadata.get("events") == fast.metadata.get("events")


# -- the FMI calls one by one, through fmpy ------------------------------------------------------------

PYTHON_FMUS = ("TwoLinkArm", "EllipseTrajectory", "AdaptiveComputedTorque", "PDComputedTorque",
               "CoopArmsPlant", "CoopTrajectory", "CoopAdaptiveController", "CoopRBFController")


class _Instance:
    """An FMU instance through fmpy with a logger that keeps every message."""

    def __init__(self, fmu: Path, name: str, fast: bool):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import (FMU2Slave, defaultCallbacks, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)

        self.md = read_model_description(str(fmu))
        self.messages = []

        def log(_env, _name, status, category, message):
            self.messages.append((int(status), (category or b"").decode(), (message or b"").decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory
        self.f = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(fmu)),
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        with _Env(None if fast else "0"):
            self.f.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.name = name

    def taken(self):
        return [_fast(s) for s in _slaves() if getattr(s, "instance_name", None) == self.name]


def _reals(md, causality):
    return [v for v in md.modelVariables if v.type == "Real" and v.causality == causality]


def _call_sequence(md, rng, n_ops=400):
    """A random but fixed sequence of FMI calls of the kinds a host makes: sets of inputs (some
    twice, some mixed with a tunable parameter), gets of any Reals (outputs right after the sets
    they depend on, inputs, parameters), steps (some of them far out of range, which a block
    discards with a logged message), an FMU state saved and restored; at the end the calls that
    raise inside the slave: a fixed parameter set after initialisation, an Integer read as a Real."""
    inputs = [v.valueReference for v in _reals(md, "input")]
    outputs = [v.valueReference for v in _reals(md, "output")]
    tunable = [v.valueReference for v in md.modelVariables
               if v.type == "Real" and v.causality == "parameter" and v.variability == "tunable"]
    readable = inputs + outputs
    ops = []
    for _ in range(n_ops):
        r = rng.random()
        if r < 0.33 and inputs:
            k = int(rng.integers(1, len(inputs) + 1))
            vrs = list(rng.choice(inputs, size=k, replace=True))
            ops.append(("set", vrs, list(rng.normal(scale=0.3, size=k))))
        elif r < 0.38 and inputs and tunable:
            vrs = [int(rng.choice(inputs)), int(rng.choice(tunable))]
            ops.append(("set", vrs, [float(rng.normal(scale=0.3)), None]))   # None: the parameter's own value
        elif r < 0.73:
            k = int(rng.integers(0, len(readable) + 1))
            ops.append(("get", list(rng.choice(readable, size=k, replace=True)) if k else []))
        elif r < 0.95:
            ops.append(("step", 1e-3))
        elif r < 0.965 and inputs:
            ops.append(("set", [int(rng.choice(inputs))], [1e300]))          # a step from here fails
        else:
            ops.append(("state",))
    fixed = [v.valueReference for v in md.modelVariables
             if v.type == "Real" and v.causality == "parameter" and v.variability == "fixed"]
    integers = [v.valueReference for v in md.modelVariables if v.type in ("Integer", "Boolean")]
    if fixed:
        ops.append(("set", [fixed[0]], [0.5]))
    if integers:
        ops.append(("get", [integers[0]]))
    ops.append(("get", readable[:3]))
    return ops


def _replay(fmu: Path, fast: bool, ops, tunable_values):
    """The values, statuses and messages the calls ``ops`` give on a fresh instance."""
    # a name of its own: an instance that raised is kept alive on purpose (armcosim_fmu_support's
    # _hold_references), so earlier replays' slaves are still in the process
    inst = _Instance(fmu, f"replay-{next(_SERIAL)}", fast)
    f, seen = inst.f, []
    getreal, setreal = f.fmi2GetReal, f.fmi2SetReal
    status_of = ctypes.c_double()
    try:
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        taken = inst.taken()
        t, saved = 0.0, None
        for op in ops:
            if op[0] == "set":
                vals = [tunable_values[vr] if v is None else v for vr, v in zip(op[1], op[2])]
                n = len(op[1])
                status = f.dll.fmi2SetReal(f.component, (ctypes.c_uint * max(n, 1))(*map(int, op[1])),
                                           ctypes.c_size_t(n), (ctypes.c_double * max(n, 1))(*map(float, vals)))
                seen.append(("set", int(status)))
            elif op[0] == "get":
                n = len(op[1])
                out = (ctypes.c_double * max(n, 1))()
                status = f.dll.fmi2GetReal(f.component, (ctypes.c_uint * max(n, 1))(*map(int, op[1])),
                                           ctypes.c_size_t(n), out)
                seen.append(("get", int(status), bytes(out) if status == 0 else None))
            elif op[0] == "step":
                status = f.dll.fmi2DoStep(f.component, ctypes.c_double(t), ctypes.c_double(op[1]), 1)
                f.dll.fmi2GetRealStatus(f.component, 2, ctypes.byref(status_of))   # fmi2LastSuccessfulTime
                seen.append(("step", int(status), status_of.value if math.isfinite(status_of.value) else "nan"))
                if status == 0:
                    t += op[1]
            elif saved is None:
                saved = f.getFMUstate()
                seen.append(("saved", t))
            else:
                f.setFMUstate(saved)
                f.freeFMUstate(saved)
                saved = None
                seen.append(("restored",))
        if saved is not None:
            f.freeFMUstate(saved)
        f.terminate()
    finally:
        f.freeInstance()
    del getreal, setreal
    return seen, inst.messages, taken


@pytest.mark.parametrize("model", PYTHON_FMUS)
def test_fmi_calls_one_by_one_give_the_same_bits_and_messages_with_and_without_the_fast_path(model, fmu_dir):
    fmu = fmu_dir / f"{model}.fmu"
    probe = _Instance(fmu, "probe", True)
    try:
        tunable_values = {v.valueReference: probe.f.getReal([v.valueReference])[0] for v in probe.md.modelVariables
                          if v.type == "Real" and v.causality == "parameter" and v.variability == "tunable"}
        md = probe.md
    finally:
        probe.f.freeInstance()
    ops = _call_sequence(md, np.random.default_rng(29))
    slow, slow_messages, taken_off = _replay(fmu, False, ops, tunable_values)
    fast, fast_messages, taken_on = _replay(fmu, True, ops, tunable_values)
    assert taken_on == [True] and taken_off == [False], (taken_on, taken_off)
    kinds = {entry[0] for entry in slow}
    assert {"get", "set", "step"} <= kinds
    assert len(slow) == len(fast)
    for k, (a, b) in enumerate(zip(slow, fast)):
        assert a == b, f"{model}: call result {k} ({ops[k][0] if k < len(ops) else ''}) differs with the fast path: {a!r} != {b!r}"
    # what was logged, in order: the discarded steps' reasons and the refusals at the end
    assert slow_messages == fast_messages
    assert any(status != 0 for status, _c, _m in slow_messages), "the sequence never made the FMU log a problem"


_PLANTED = """
import sys
from pathlib import Path
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
f = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="planted")
f.instantiate()
f.setupExperiment(startTime=0.0)
f.enterInitializationMode()
f.exitInitializationMode()
import gc, pythonfmu
gc.collect()
slaves = [o for o in gc.get_objects() if isinstance(o, pythonfmu.Fmi2Slave)]
print("fast", [bool(s.__dict__.get("_armcosim_fast_path")) for s in slaves])
f.terminate()
f.freeInstance()
"""


def test_the_loader_runs_no_module_planted_under_its_registry_name(fmu_dir, tmp_path):
    """The loader finds the slaves' registry in ``sys.modules`` and never imports it: a file of
    that name in the host's working folder (on ``sys.path`` of ``python -c``) is not run."""
    import subprocess
    marker = tmp_path / "ran"
    (tmp_path / "armcosim_fmu_announce.py").write_text(f"open({str(marker)!r}, 'w').write('x')\ncreated = {{}}\n")
    done = subprocess.run([sys.executable, "-c", _PLANTED, str(fmu_dir / "EllipseTrajectory.fmu")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert not marker.exists(), "the planted armcosim_fmu_announce.py was imported"
    assert "fast [True]" in done.stdout, done.stdout
