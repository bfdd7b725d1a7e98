"""Every FMU keeps its promise about fixed parameters: what its modelDescription declares
``variability="fixed"`` cannot be set once initialisation has ended (FMI 2.0, section 3.2.3:
fixed parameters may be set only before ``fmi2ExitInitializationMode``), while tunable ones
can. The pythonfmu blocks and their C twins alike, through fmpy on the built .fmu files.

Oracle: each FMU's own modelDescription (which variables are fixed, which tunable). A refused
call raises FMICallException (fmi2Error from the C twins; pythonfmu 0.7 turns a Python
exception into fmi2Fatal); a C twin's value must be unchanged after the refusal, and the
tunable parameter must still take a new value (so a block refusing everything cannot pass).
"""
from __future__ import annotations

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

pytestmark = pytest.mark.fmu

MODELS = ("TwoLinkArm", "TwoLinkArmC", "EllipseTrajectory", "EllipseTrajectoryC", "AdaptiveComputedTorque",
          "AdaptiveComputedTorqueC", "CoopArmsPlant", "CoopTrajectory", "CoopAdaptiveController", "CoopRBFController")


def _params(fmu_dir, model):
    md = read_model_description(str(fmu_dir / f"{model}.fmu"))
    fixed = [v for v in md.modelVariables if v.causality == "parameter" and v.variability == "fixed"]
    tunable = [v for v in md.modelVariables if v.causality == "parameter" and v.variability == "tunable"]
    return md, fixed, tunable


def _initialised(fmu_dir, tmp_path, model, md, name):
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_dir / f"{model}.fmu"), str(tmp_path / name)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


def _accessors(s, v):
    get = {"Real": s.getReal, "Integer": s.getInteger, "Boolean": s.getBoolean}[v.type]
    put = {"Real": s.setReal, "Integer": s.setInteger, "Boolean": s.setBoolean}[v.type]
    return get, put


def _other(value, v):
    if v.type == "Boolean":
        return not value
    return value + 1 if v.type == "Integer" else value * 1.25 + 0.5


def _free(s):
    try:
        s.terminate()
    except FMICallException:
        pass
    s.freeInstance()


@pytest.mark.parametrize("model", MODELS)
def test_fixed_parameters_refuse_after_initialisation_and_tunable_ones_do_not(fmu_dir, tmp_path, model):
    if not (fmu_dir / f"{model}.fmu").is_file():
        pytest.fail(f"{model}.fmu was not built")
    md, fixed, tunable = _params(fmu_dir, model)
    assert fixed, f"{model} declares no fixed parameter"
    native = model.endswith("C")
    # a C twin survives a refused call, so one instance serves all; a pythonfmu instance is
    # unusable after its fmi2Fatal, so each fixed parameter gets a fresh one
    s = _initialised(fmu_dir, tmp_path, model, md, "shared") if native else None
    try:
        for k, v in enumerate(fixed):
            inst = s if native else _initialised(fmu_dir, tmp_path, model, md, f"i{k}")
            get, put = _accessors(inst, v)
            before = get([v.valueReference])[0]
            with pytest.raises(FMICallException):
                put([v.valueReference], [_other(before, v)])
            if native:
                assert get([v.valueReference])[0] == before, f"{model}: {v.name} changed by a refused call"
            else:
                _free(inst)
        if tunable:
            inst = s if native else _initialised(fmu_dir, tmp_path, model, md, "tunable")
            v = tunable[0]
            get, put = _accessors(inst, v)
            new = _other(get([v.valueReference])[0], v)
            put([v.valueReference], [new])
            assert get([v.valueReference])[0] == new, f"{model}: tunable {v.name} not taken"
            if not native:
                _free(inst)
    finally:
        if s is not None:
            _free(s)
