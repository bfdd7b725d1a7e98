"""armcosim: FMI 2.0 co-simulation components and master for adaptive control of robot arms.

The top-level names are imported lazily so ``import armcosim`` stays cheap.
"""
from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "run_scenario": ("armcosim.master", "run_scenario"),
    "check_scenario": ("armcosim.master", "check_scenario"),
    "resolve": ("armcosim.master", "resolve"),
    "Execution": ("armcosim.master", "Execution"),
    "load_scenario": ("armcosim.api", "load_scenario"),
    "Scenario": ("armcosim.scenario", "Scenario"),
    "SimulationResult": ("armcosim.results", "SimulationResult"),
    "load_result": ("armcosim.results", "load"),
    "compare": ("armcosim.results", "compare"),
    "rerun_scenario": ("armcosim.provenance", "rerun_scenario"),
    "with_parameters": ("armcosim.api", "with_parameters"),
    "with_inputs": ("armcosim.api", "with_inputs"),
    "with_experiment": ("armcosim.api", "with_experiment"),
    "with_connections": ("armcosim.api", "with_connections"),
    "overlay": ("armcosim.api", "overlay"),
    "ArmCosimError": ("armcosim.errors", "ArmCosimError"),
    "ScenarioError": ("armcosim.errors", "ScenarioError"),
    "StepError": ("armcosim.errors", "StepError"),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'armcosim' has no attribute {name!r}") from None
    import importlib
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


class _Package(type(__import__("sys"))):
    """``armcosim.overlay`` is the API function, and ``armcosim/overlay.py`` a submodule: Python
    sets an imported submodule as its package's attribute, which replaced the function (the
    second ``armcosim.overlay(...)`` raised "'module' object is not callable").  A submodule
    never replaces a top-level name; it stays importable (``importlib.import_module``)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _LAZY and isinstance(value, type(self).__mro__[1]):
            return
        super().__setattr__(name, value)


__import__("sys").modules[__name__].__class__ = _Package
