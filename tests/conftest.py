"""Session fixtures: the FMUs are built once per test session into a temporary folder.

``fmu_dir`` builds every ``fmus/*_fmu.py`` with ``build_fmus.py`` (the same code path as
the README's first command) and puts the folder on ``ARMCOSIM_FMU_PATH`` so scenario files
resolve their FMUs there, not in a possibly stale ``build/fmus``.
"""
from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def _load_top_level(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder with freshly built FMUs (the pythonfmu ones and the C plant)."""
    out = tmp_path_factory.mktemp("fmus")
    build = _load_top_level("build_fmus")
    rc = build.main(["--out", str(out), "--quiet"])
    assert rc == 0, "build_fmus.py failed (see its output above)"
    old = os.environ.get("ARMCOSIM_FMU_PATH")
    os.environ["ARMCOSIM_FMU_PATH"] = str(out) + (os.pathsep + old if old else "")
    yield out
    if old is None:
        os.environ.pop("ARMCOSIM_FMU_PATH", None)
    else:
        os.environ["ARMCOSIM_FMU_PATH"] = old


@pytest.fixture(scope="session")
def scenarios_dir() -> Path:
    return SCENARIOS
