"""Fixtures of the RBF-controller tests: one FMU instance through fmpy's FMI 2.0 C API,
with its log messages captured (so an initialisation error can be checked by its text)."""
from __future__ import annotations

from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


class Driver:
    """One instance of an FMU, variables by name, the FMU logger collected in ``messages``."""

    def __init__(self, path: Path, name: str, unzip: Path):
        import fmpy.fmi2 as F
        self.md = read_model_description(str(path))
        self.var = {v.name: v for v in self.md.modelVariables}
        self.messages: list[str] = []
        self.poisoned = False

        def logger(env, inst, status, cat, msg):
            self.messages.append(msg.decode())
        cb = F.fmi2CallbackFunctions()
        cb.logger = F.fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = F.fmi2CallbackAllocateMemoryTYPE(F.calloc)
        cb.freeMemory = F.fmi2CallbackFreeMemoryTYPE(F.free)
        self._cb = cb
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path), unzipdir=str(unzip)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(loggingOn=True, callbacks=cb)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()

    def set(self, mapping: dict) -> None:
        for name, value in mapping.items():
            v = self.var[name]
            {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
             "Boolean": self.fmu.setBoolean}[v.type]([v.valueReference], [value])

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.var[n].valueReference for n in names])

    def free(self) -> None:
        # pythonfmu 0.7 releases a slave's Python objects when an exception escapes it and
        # again in fmi2FreeInstance, which corrupts memory: such an instance is leaked
        # (``poisoned``), as the master does
        if not self.poisoned:
            self.fmu.freeInstance()


@pytest.fixture
def driver(fmu_dir, tmp_path):
    made = []

    def make(model: str) -> Driver:
        d = Driver(fmu_dir / f"{model}.fmu", f"{model}_{len(made)}", tmp_path / f"u{len(made)}")
        made.append(d)
        return d
    yield make
    for d in made:
        d.free()
