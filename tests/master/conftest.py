"""Session fixtures for the master's tests: C FMUs and a pythonfmu FMU built into a temporary folder."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from testfmus import KINDS, build_c_fmu, build_kind, gcc_available

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder with CGain, CIntegrator, CSource, variants with units / without dependencies, and the Python slave."""
    if not gcc_available():
        pytest.skip("gcc is needed to build the C test FMUs")
    d = tmp_path_factory.mktemp("fmus")
    build_c_fmu("gain", d)
    build_c_fmu("integrator", d)
    build_c_fmu("source", d)
    build_c_fmu("func", d)
    for kind, name in (("gain", "CGainS"), ("integrator", "CIntegratorS"), ("source", "CSourceS")):
        build_c_fmu(kind, d, name=name, state=True)      # canGetAndSetFMUstate: the adaptive algorithm's tests
    build_c_fmu("integrator", d, name="CIntegratorMetre", units={"u": "m/s", "y": "m"})
    build_c_fmu("gain", d, name="CGainRad", units={"u": "rad", "y": "rad"})
    build_c_fmu("gain", d, name="CGainUndeclared", declare_dependencies=False)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f",
                    str(HERE / "py_slaves" / "am_master_test_slave.py"), "-d", str(d)],
                   check=True, capture_output=True)
    return d


@pytest.fixture(scope="session")
def kinds_dir(tmp_path_factory) -> Path:
    """Folder with the C FMUs of other kinds (FMI 3.0 CS, ME ball in 2.0 and 3.0, early stop, strings)."""
    if not gcc_available():
        pytest.skip("gcc is needed to build the C test FMUs")
    d = tmp_path_factory.mktemp("kinds")
    for kind in KINDS:
        build_kind(kind, d)
    return d


@pytest.fixture(autouse=True)
def _fmu_path(request, monkeypatch):
    """Point ARMCOSIM_FMU_PATH at the session's FMUs for tests that use them."""
    dirs = [str(request.getfixturevalue(f)) for f in ("fmu_dir", "kinds_dir") if f in request.fixturenames]
    if dirs:
        monkeypatch.setenv("ARMCOSIM_FMU_PATH", os.pathsep.join(dirs))


@pytest.fixture
def write_scenario(tmp_path):
    """``write_scenario(text, name="s.toml") -> Path`` (text is dedented)."""
    def write(text: str, name: str = "s.toml") -> Path:
        p = tmp_path / name
        p.write_text(textwrap.dedent(text))
        return p
    return write
