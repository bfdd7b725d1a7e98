"""Session fixtures: the FMUs are built once per test session into a temporary folder.

``fmu_dir`` builds every ``fmus/*_fmu.py`` with ``build_fmus.py`` (the same code path as
the README's first command) and puts the folder on ``ARMCOSIM_FMU_PATH`` so scenario files
resolve their FMUs there, not in a possibly stale ``build/fmus``.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder with freshly built FMUs (the pythonfmu ones and the C plant)."""
    out = tmp_path_factory.mktemp("fmus")
    # in a fresh interpreter, as the README runs it: once a pythonfmu FMU has run in this
    # process, `pythonfmu` in sys.modules is the copy bundled in that FMU (no binaries)
    done = subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"build_fmus.py failed:\n{done.stdout}\n{done.stderr}"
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
