"""A pythonfmu FMU of ours in a C host with an empty environment (issue 13).

``tools/hostlib/fmi2_host.c`` is a minimal FMI 2.0 host compiled here with gcc: no Python in it.
The FMU's ``binaries/linux64/<model>.so`` is our loader (tools/fmubuild/loader), which
finds a Python by itself (``$ARMCOSIM_FMU_PYTHON``, the Python recorded at build time,
``python3`` on PATH) and forwards to pythonfmu's library beside it.

Oracle for the plant's numbers: the hand-written C twin ``TwoLinkArmC`` (same equations,
same RK4, no Python), driven by the same host the same way; the two agree to 1e-12 rad
(both evaluate the same IEEE operations; the C twin's own tests hold it bit-identical).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import hostlib
import pytest

from subproc import report
from fmpy import read_model_description

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    return hostlib.build_c_host(tmp_path_factory.mktemp("c_host"))


def _unzip(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


class Plant:
    def __init__(self, fmu: Path, dest: Path):
        md = read_model_description(str(fmu))
        self.guid = md.guid
        self.dir = _unzip(fmu, dest)
        self.library = self.dir / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
        vr = {v.name: v.valueReference for v in md.modelVariables}
        self.phi1, self.tau1 = vr["phi[1]"], vr["tau[1]"]

    def run(self, host, cycles, steps, env, library=None):
        cmd = [str(host), str(library or self.library), str(self.dir), self.guid, str(cycles), str(steps),
               str(self.phi1), str(self.tau1), "0.5"]
        return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)


def _value(proc) -> float:
    assert proc.returncode == 0, "the C host failed: " + report(proc)
    return float(next(line.split()[1] for line in proc.stdout.splitlines() if line.startswith("value ")))


@pytest.fixture
def plants(fmu_dir, tmp_path):
    return Plant(fmu_dir / "TwoLinkArm.fmu", tmp_path / "py"), Plant(fmu_dir / "TwoLinkArmC.fmu", tmp_path / "c")


def test_c_host_drives_the_pythonfmu_plant_with_an_empty_environment(c_host, plants):
    py, c = plants
    got = _value(py.run(c_host, 1, 1000, env={}))
    want = _value(c.run(c_host, 1, 1000, env={}))
    assert abs(got - want) <= 1e-12, (got, want)
    assert abs(want) > 0.1          # the torque moved the arm: the comparison is not of two zeros


def test_200_instantiate_free_cycles_and_exit_in_the_c_host(c_host, plants):
    py, _ = plants
    proc = py.run(c_host, 200, 1, env={})
    assert proc.returncode == 0, report(proc)
    assert "log:" not in proc.stdout


def _break_record(plant: Plant) -> None:
    record = plant.dir / "resources" / "armcosim_python.txt"
    record.write_text("libpython=/nonexistent/libpython3.so\nhome=/nonexistent\npath=/nonexistent\n")


def test_no_usable_python_gives_one_line_not_a_crash(c_host, plants):
    # the machine of the build's Python is gone, no override, and no python3 on PATH (or one
    # without numpy: /usr/bin/python3 here has none): fmi2Instantiate logs one line and
    # returns NULL; the host (exit code 5 for a NULL instance) is not killed by a signal
    py, _ = plants
    _break_record(py)
    for env in ({"PATH": "/nonexistent"}, {"PATH": "/usr/bin:/bin", "ARMCOSIM_FMU_PYTHON": "/nonexistent/python3"}):
        proc = py.run(c_host, 1, 1, env=env)
        assert proc.returncode == 5, (env, proc.returncode, proc.stdout, proc.stderr)
        logs = [line for line in proc.stdout.splitlines() if line.startswith("log:")]
        assert len(logs) == 1, logs
        assert "no usable Python 3" in logs[0] and "/nonexistent/libpython3.so" in logs[0], logs[0]
        assert "ARMCOSIM_FMU_PYTHON" in logs[0]
    assert "/nonexistent/python3: did not run" in logs[0]


def test_override_names_the_python(c_host, plants):
    # with the recorded Python gone, $ARMCOSIM_FMU_PYTHON pointing at this interpreter works
    py, c = plants
    _break_record(py)
    got = _value(py.run(c_host, 1, 100, env={"ARMCOSIM_FMU_PYTHON": sys.executable}))
    assert abs(got - _value(c.run(c_host, 1, 100, env={}))) <= 1e-12


def test_host_env_still_overrides(c_host, plants):
    # armcosim host-env (libpython preloaded, PYTHONHOME/PYTHONPATH set) is used as it is,
    # even when nothing else would be found
    from armcosim.master.fmi.hostenv import host_environment
    py, c = plants
    _break_record(py)
    env = {k: v for k, v in host_environment().items() if k in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
    env["PATH"] = "/nonexistent"
    got = _value(py.run(c_host, 1, 100, env=env))
    assert abs(got - _value(c.run(c_host, 1, 100, env={}))) <= 1e-12


def test_pythonfmu_library_is_kept_beside_the_loader(fmu_dir):
    with zipfile.ZipFile(fmu_dir / "TwoLinkArm.fmu") as z:
        names = set(z.namelist())
    assert {"binaries/linux64/TwoLinkArm.so", "binaries/linux64/libpythonfmu-export.so",
            "resources/armcosim_python.txt"} <= names
    assert shutil.which("gcc"), "gcc builds the loader"


# ------------------------------------------------------------- who can steer the loader (issue 26)

_PLANT = "import os\nos.close(os.open({marker!r}, os.O_CREAT | os.O_WRONLY, 0o600))\nraise ImportError('planted')\n"


def _plant_numpy(folder: Path, marker: Path) -> Path:
    """A ``numpy`` package in ``folder`` that leaves ``marker`` when imported (and fails)."""
    (folder / "numpy").mkdir(parents=True)
    (folder / "numpy" / "__init__.py").write_text(_PLANT.format(marker=str(marker)))
    return folder


def _record(plant: Plant) -> dict[str, str]:
    text = (plant.dir / "resources" / "armcosim_python.txt").read_text()
    return dict(line.split("=", 1) for line in text.splitlines() if "=" in line and not line.startswith("#"))


def _write_record(plant: Plant, **fields: str) -> None:
    (plant.dir / "resources" / "armcosim_python.txt").write_text("".join(f"{k}={v}\n" for k, v in fields.items()))


def test_a_numpy_in_the_hosts_working_folder_never_runs(c_host, plants, tmp_path):
    """The host runs in a folder holding a planted ``numpy/``. Before: the loader asked
    ``'<exe>' -c QUERY`` through /bin/sh, ``-c`` put the working folder first on sys.path and
    the planted numpy ran in the query and then in the host. Now the query runs ``-I``."""
    py, c = plants
    _break_record(py)
    marker = tmp_path / "ran"
    work = _plant_numpy(tmp_path / "work", marker)
    cmd = [str(c_host), str(py.library), str(py.dir), py.guid, "1", "100", str(py.phi1), str(py.tau1), "0.5"]
    proc = subprocess.run(cmd, env={"ARMCOSIM_FMU_PYTHON": sys.executable}, cwd=work, capture_output=True,
                          text=True, timeout=300)
    assert not marker.exists(), "the planted numpy ran"
    assert abs(_value(proc) - _value(c.run(c_host, 1, 100, env={}))) <= 1e-12


def test_a_quote_in_the_override_is_not_a_shell_command(c_host, plants, tmp_path):
    py, _ = plants
    _break_record(py)
    marker = tmp_path / "injected"
    proc = py.run(c_host, 1, 1, env={"PATH": "/nonexistent",
                                      "ARMCOSIM_FMU_PYTHON": f"/nonexistent/python3'; echo x > '{marker}'; '"})
    assert proc.returncode == 5 and not marker.exists(), (proc.stdout, proc.stderr)
    assert "did not run" in proc.stdout


def test_a_relative_override_is_refused(c_host, plants):
    py, _ = plants
    _break_record(py)
    proc = py.run(c_host, 1, 1, env={"PATH": "/nonexistent", "ARMCOSIM_FMU_PYTHON": "python3"})
    assert proc.returncode == 5 and "python3: not an absolute path; refused" in proc.stdout, proc.stdout


@pytest.mark.parametrize("how", ["world-writable", "relative", "other user"])
def test_a_recorded_path_others_can_change_is_not_trusted(how, c_host, plants, tmp_path):
    """The record's ``path=`` names a folder another user could fill (the build venv under /tmp
    on another machine, recreated by someone else): its planted numpy must not run, and the
    one-line message says why the record was refused."""
    import os
    py, _ = plants
    rec = _record(py)
    marker = tmp_path / "ran"
    evil = _plant_numpy(tmp_path / "evil", marker)
    if how == "world-writable":
        os.chmod(evil, 0o777)
        path, why = str(evil), "can be written by other users (mode 777)"
    elif how == "relative":
        path, why = os.path.relpath(evil, py.dir), "not an absolute path"
    else:
        if os.geteuid() != 0:
            pytest.skip("making a folder another user's needs root")
        os.chown(evil, 65534, 65534)
        path, why = str(evil), "belongs to another user (uid 65534)"
    _write_record(py, libpython=rec["libpython"], home=rec["home"], path=path)
    cmd = [str(c_host), str(py.library), str(py.dir), py.guid, "1", "1", str(py.phi1), str(py.tau1), "0.5"]
    proc = subprocess.run(cmd, env={"PATH": "/nonexistent"}, cwd=py.dir, capture_output=True, text=True,
                          timeout=300)
    assert not marker.exists(), "the planted numpy ran"
    assert proc.returncode == 5, (proc.returncode, proc.stdout, proc.stderr)
    assert why in proc.stdout and "the build's Python" in proc.stdout, proc.stdout
