"""FMU state round trips through fmpy's FMI 2.0 C API, for every FMU (Python and C).

Oracle: the FMU itself. After ``s = getFMUstate()`` at step k, running steps k..k+M with a
fixed input sequence, restoring ``s`` and running the same steps again must give the same
outputs *bit for bit* (the state must hold everything the future depends on: integrator
state, estimates, Γ(t) through the time, reset counters, held torque, parameters). The
same holds for ``serializeFMUstate`` -> bytes -> ``deSerializeFMUstate``, into the same
instance and into a fresh instance. Tolerance: none (``tobytes`` equality, so -0.0 and NaN
patterns count too), because a restored state that is "close" would make rollback-based
masters non-reproducible.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

pytestmark = pytest.mark.fmu

H = 1e-3
WARMUP = 40
HORIZON = 60

#: Per model: parameter overrides that exercise the whole state, and the input generator
#: (a function of the step index and a numpy Generator, returning {input name: value}).
PHI0 = {"phi0[1]": -0.13744787850815865, "phi0[2]": 1.8456920838112136,
        "dphi0[1]": 0.09526911934581185}
PLANT = {"params": {**PHI0, "fv[1]": 0.2, "fc[2]": 0.1, "n_substeps": 2},
         "inputs": lambda k, rng: {"tau[1]": 30.0 + 5.0 * rng.standard_normal(),
                                   "tau[2]": 5.0 + 2.0 * rng.standard_normal()}}


def _controller_inputs(k, rng):
    t = k * H
    out = {}
    for j, (base, amp) in enumerate(((-0.13, 0.05), (1.84, 0.05))):
        out[f"phi[{j + 1}]"] = base + amp * np.sin(3 * t) + 1e-3 * rng.standard_normal()
        out[f"phi_d[{j + 1}]"] = base + amp * np.sin(3 * t + 0.2)
        out[f"dphi[{j + 1}]"] = 0.1 * np.cos(3 * t) + 1e-2 * rng.standard_normal()
        out[f"dphi_d[{j + 1}]"] = 0.1 * np.cos(3 * t + 0.2)
        out[f"ddphi[{j + 1}]"] = -0.3 * np.sin(3 * t) + 0.5 * rng.standard_normal()
        out[f"ddphi_d[{j + 1}]"] = -0.3 * np.sin(3 * t + 0.2)
    return out


CONTROLLER = {
    # Γ(t) of eq. (34) (alpha, R1 > 0) and a narrow bound so that resets (32)-(33) happen
    "params": {"alpha": 2.0, "R1[1]": 50.0, "R1[2]": 30.0, "gamma0[1]": 4e4, "gamma0[2]": 2e4,
               "p_low[2]": 1.49, "p_high[2]": 1.51, "delta": 1e-3, "estimate[3]": True,
               "p_high[3]": 5.0},
    "inputs": _controller_inputs}
TRAJECTORY = {"params": {"omega": 0.7}, "inputs": lambda k, rng: {}}

CASES = {"TwoLinkArm": PLANT, "TwoLinkArmC": PLANT, "EllipseTrajectory": TRAJECTORY,
         "AdaptiveComputedTorque": CONTROLLER}


class Instance:
    """One FMU instance through fmpy's ``FMU2Slave``, values by name."""

    def __init__(self, path: Path, case: dict, name: str):
        self.md = read_model_description(str(path))
        self.var = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v.valueReference for v in self.md.modelVariables
                        if v.causality == "output" and v.type == "Real"]
        self.messages = []
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.set(case["params"])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.case = case
        self.k = 0

    def set(self, values: dict) -> None:
        for name, value in values.items():
            v = self.var[name]
            {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
             "Boolean": self.fmu.setBoolean}[v.type]([v.valueReference], [value])

    def run(self, n: int, seed: int) -> np.ndarray:
        """n steps from the current step index with inputs drawn from ``seed``; the outputs
        before every step and after the last, as one array."""
        rng = np.random.default_rng([seed, self.k])
        rows = []
        for _ in range(n):
            self.set(self.case["inputs"](self.k, rng))
            rows.append(self.fmu.getReal(self.outputs))
            self.fmu.doStep(self.k * H, H)
            self.k += 1
        rows.append(self.fmu.getReal(self.outputs))
        return np.array(rows)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def _identical(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.fixture(params=sorted(CASES))
def model(request, fmu_dir) -> tuple[str, Path]:
    path = fmu_dir / f"{request.param}.fmu"
    if not path.is_file():
        pytest.fail(f"{path.name} was not built into {fmu_dir}")
    return request.param, path


def test_model_declares_state_capabilities(model):
    _, path = model
    cs = read_model_description(str(path)).coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate


def test_get_step_set_step_is_bit_identical(model):
    name, path = model
    inst = Instance(path, CASES[name], "a")
    try:
        inst.run(WARMUP, seed=1)
        k0 = inst.k
        state = inst.fmu.getFMUstate()
        first = inst.run(HORIZON, seed=2)
        inst.fmu.setFMUstate(state)
        inst.k = k0
        second = inst.run(HORIZON, seed=2)
        # and once more from the same state object (a state must survive being set)
        inst.fmu.setFMUstate(state)
        inst.k = k0
        third = inst.run(HORIZON, seed=2)
        inst.fmu.freeFMUstate(state)
    finally:
        inst.close()
    assert not _identical(first[0], first[-1]), f"{name}: outputs did not change over the horizon"
    assert _identical(first, second), (
        f"{name}: after setFMUstate the outputs differ (max |diff| = {np.nanmax(np.abs(first - second)):.3g})")
    assert _identical(first, third), f"{name}: a state object set twice does not restore twice"


def test_serialize_round_trip_is_bit_identical(model):
    name, path = model
    inst = Instance(path, CASES[name], "a")
    other = None
    try:
        inst.run(WARMUP, seed=1)
        k0 = inst.k
        state = inst.fmu.getFMUstate()
        blob = bytes(inst.fmu.serializeFMUstate(state))
        assert blob == bytes(inst.fmu.serializeFMUstate(state)), f"{name}: serialisation is not deterministic"
        inst.fmu.freeFMUstate(state)
        first = inst.run(HORIZON, seed=2)
        inst.run(7, seed=3)                     # move away from the saved state

        restored = inst.fmu.deSerializeFMUstate(blob)
        inst.fmu.setFMUstate(restored)
        inst.fmu.freeFMUstate(restored)
        inst.k = k0
        again = inst.run(HORIZON, seed=2)

        # a fresh instance (other parameters set at start-up) takes the whole state too
        other = Instance(path, {**CASES[name], "params": {}}, "b")
        other.run(3, seed=4)
        restored = other.fmu.deSerializeFMUstate(blob)
        other.fmu.setFMUstate(restored)
        other.fmu.freeFMUstate(restored)
        other.k = k0
        elsewhere = other.run(HORIZON, seed=2)
    finally:
        inst.close()
        if other is not None:
            other.close()
    assert _identical(first, again), (
        f"{name}: after serialise/deserialise the outputs differ "
        f"(max |diff| = {np.nanmax(np.abs(first - again)):.3g})")
    assert _identical(first, elsewhere), (
        f"{name}: a deserialised state set into a fresh instance gives other outputs "
        f"(max |diff| = {np.nanmax(np.abs(first - elsewhere)):.3g})")


def test_controller_state_covers_resets_and_time_varying_gain(fmu_dir):
    """The controller case above really exercises resets and Γ(t) (else the test is weak)."""
    inst = Instance(fmu_dir / "AdaptiveComputedTorque.fmu", CONTROLLER, "a")
    try:
        names = {v.valueReference: v.name for v in inst.md.modelVariables}
        rows = inst.run(WARMUP + HORIZON, seed=1)
    finally:
        inst.close()
    col = {names[vr]: i for i, vr in enumerate(inst.outputs)}
    assert rows[-1, col["resets"]] > 0
    assert rows[-1, col["gamma[1]"]] > rows[0, col["gamma[1]"]]
