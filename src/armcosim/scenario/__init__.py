"""Scenarios: the one reader of scenario files (TOML, SSP) into a frozen, FMI-free :class:`Scenario`.

:func:`load_scenario` reads a ``.toml`` file (or an SSP 1.0 archive), checks everything that
can be checked without opening an FMU and returns a frozen :class:`Scenario`; the checks
against the FMUs' modelDescriptions happen later, in :func:`armcosim.master.resolve`.
"""
from __future__ import annotations

from .model import (ALGORITHMS, GRID_RTOL, Component, Connection, Event, Experiment, Output, Scenario, Setting,
                    Value)
from .search import find_fmu, fmu_search_path
from .toml import load_scenario, parse_override_value

__all__ = ["ALGORITHMS", "GRID_RTOL", "Component", "Connection", "Event", "Experiment", "Output", "Scenario",
           "Setting", "Value", "find_fmu", "fmu_search_path", "load_scenario", "parse_override_value"]
