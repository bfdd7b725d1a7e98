"""Our pythonfmu FMUs together in one interpreter, as other hosts put them (issue 13).

Every FMU bundles its helpers under module names private to its build (a hash of what is
bundled) and imports them all at instantiation, so FMUs from one build or several run in
one process in any order, side by side or one after another, while fmpy deletes each
extraction folder behind it. Each probe runs in a fresh interpreter in which ``armcosim``
cannot be imported (the FMUs are self-contained), through fmpy and the FMI C API.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from subproc import report

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[2]
PYTHON_FMUS = ("AdaptiveComputedTorque", "CoopAdaptiveController", "CoopArmsPlant",
               "CoopRBFController", "CoopTrajectory", "EllipseTrajectory", "TwoLinkArm")


def test_every_fmu_one_after_another_in_both_orders(run_without_package):
    # simulate_fmu extracts to a temporary folder and deletes it after each run; the second
    # FMU used to fail with "cannot import name 'kinematics' from 'armcosim_models'". Each
    # FMU's result must not depend on which FMUs ran before it: bit-identical in both orders.
    run_without_package(f"""
        import numpy as np
        names = {PYTHON_FMUS!r}
        runs = {{}}
        for order in (names, names[::-1]):
            for name in order:
                r = simulate_fmu(folder + "/" + name + ".fmu", stop_time=0.05, output_interval=0.001)
                assert len(r) == 51, (name, len(r))
                runs.setdefault(name, []).append(r)
        for name, (a, b) in runs.items():
            for col in a.dtype.names:
                assert np.array_equal(a[col], b[col]), (name, col)
    """)


def test_two_different_fmus_side_by_side(run_without_package):
    # the trajectory and the plant instantiated together, stepped alternately, each from its
    # own extraction folder (the first folder deleted while the second FMU is instantiated);
    # each must give what it gives alone
    run_without_package("""
        import shutil
        import numpy as np
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        def start(name, unzip):
            md = read_model_description(folder + "/" + name + ".fmu")
            f = FMU2Slave(guid=md.guid, unzipDirectory=unzip, instanceName=name,
                          modelIdentifier=md.coSimulation.modelIdentifier)
            f.instantiate(); f.setupExperiment(startTime=0.0)
            f.enterInitializationMode(); f.exitInitializationMode()
            vrs = {v.name: v.valueReference for v in md.modelVariables}
            return f, vrs

        traj, tv = start("EllipseTrajectory", extract(folder + "/EllipseTrajectory.fmu"))
        d = extract(folder + "/TwoLinkArm.fmu")
        plant, pv = start("TwoLinkArm", d)
        shutil.rmtree(d)          # the host deletes the plant's folder while both run
        ys, phis = [], []
        for k in range(50):
            t = k * 0.001
            plant.setReal([pv["tau[1]"], pv["tau[2]"]], [0.5, -0.25])
            traj.doStep(t, 0.001); plant.doStep(t, 0.001)
            ys.append(traj.getReal([tv["y_d"]])[0]); phis.append(plant.getReal([pv["phi[1]"]])[0])
        for f in (traj, plant):
            f.terminate(); f.freeInstance()
        alone = simulate_fmu(folder + "/EllipseTrajectory.fmu", stop_time=0.05, output_interval=0.001)
        # fmpy forms t_k and h_k its own way (an ulp of either moves the outputs by ~1e-16;
        # a wrong module would move them by far more than 1e-13)
        assert np.max(np.abs(np.array(ys) - alone["y_d"][1:])) < 1e-13, "trajectory differs side by side"
        alone = simulate_fmu(folder + "/TwoLinkArm.fmu", stop_time=0.05, output_interval=0.001,
                             start_values={"tau[1]": 0.5, "tau[2]": -0.25})
        assert np.max(np.abs(np.array(phis) - alone["phi[1]"][1:])) < 1e-13, "plant differs side by side"
    """)


MARK = "return (y0 + y1 * ct - z1 * st,"
SHIFT = 0.01


@pytest.fixture(scope="module")
def marked_build(tmp_path_factory) -> Path:
    """EllipseTrajectory built from a copy of the sources whose ellipse (eq. 36) is moved by
    SHIFT in y: the same module names in the sources, a different build."""
    repo = tmp_path_factory.mktemp("marked_repo")
    for part in ("tools", "fmus", "src/armcosim/models"):
        shutil.copytree(ROOT / part, repo / part, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "build_fmus.py", repo)
    kin = repo / "src/armcosim/models/kinematics.py"
    text = kin.read_text()
    assert text.count(MARK) == 1
    kin.write_text(text.replace(MARK, f"return (y0 + {SHIFT!r} + y1 * ct - z1 * st,"))
    out = repo / "out"
    done = subprocess.run([sys.executable, str(repo / "build_fmus.py"), "--out", str(out), "--quiet",
                           "--only", "EllipseTrajectory"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return out / "EllipseTrajectory.fmu"


def test_two_builds_of_one_fmu_each_run_their_own_equations(run_without_package, marked_build):
    # original, marked, original again in one process: the marked one's y_d is the ellipse
    # moved by SHIFT, the original's is eq. (36) computed here (default parameters of the
    # FMU: y0 = 0.5, a = 0.5, b = 0.23, theta = pi/4, omega = 0.5); 1e-12 m is rounding
    run_without_package(f"""
        import math
        import numpy as np
        def y36(t, y0=0.5, a=0.5, b=0.23, th=math.pi / 4, w=0.5):
            return y0 + a * math.cos(w * t) * math.cos(th) - b * math.sin(w * t) * math.sin(th)
        runs = [simulate_fmu(p, stop_time=0.5, output_interval=0.01)
                for p in (folder + "/EllipseTrajectory.fmu", {str(marked_build)!r},
                          folder + "/EllipseTrajectory.fmu")]
        exact = np.array([y36(t) for t in runs[0]["time"]])
        assert np.max(np.abs(runs[0]["y_d"] - exact)) < 1e-12, "original build"
        assert np.max(np.abs(runs[1]["y_d"] - exact - {SHIFT!r})) < 1e-12, "marked build"
        assert np.array_equal(runs[2]["y_d"], runs[0]["y_d"]), "original build after the marked one"
    """)


#: probe code: instance ``i`` of ``md`` from the extraction folder ``d``, initialised and stepped once
_CYCLE = """\
f = FMU2Slave(guid=md.guid, unzipDirectory=d, instanceName="i%d" % i,
              modelIdentifier=md.coSimulation.modelIdentifier)
f.instantiate(); f.setupExperiment(startTime=0.0)
f.enterInitializationMode(); f.exitInitializationMode()
f.doStep(0.0, 0.001)"""


@pytest.mark.parametrize("escape", [False, True], ids=["clean", "exception-escapes"])
def test_200_instantiate_free_cycles_and_exit(run_without_package, escape):
    # pythonfmu 0.7 re-executes the slave script at every instantiation (findClass) and
    # releases a borrowed reference to the module dict each time; after an exception escaped
    # a call it releases the instance twice (cleanPyObject, then the destructor): with the old
    # FMUs the second case crashed (SIGSEGV) within 50 cycles. The probe must exit 0.
    run_without_package(f"""
        import gc, sys
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave
        path = folder + "/EllipseTrajectory.fmu"
        md = read_model_description(path)
        d = extract(path)
        fatal = 0
        for i in range(200):
{textwrap.indent(_CYCLE, " " * 12)}
            if {escape!r}:
                try:
                    f.getReal([99999])          # no such variable: a KeyError escapes the slave
                except Exception:
                    fatal += 1
            else:
                f.terminate()
            f.freeInstance()
            if i % 20 == 0:
                gc.collect()
        assert fatal == (200 if {escape!r} else 0), fatal
        entry = open(str(d) + "/resources/slavemodule.txt").read().strip()
        # one re-execution per instantiation must not leave the module dict short of references
        assert sys.getrefcount(sys.modules[entry].__dict__) < 10
        gc.collect()
    """)


def test_bundled_names_are_private_to_the_build(fmu_dir):
    # the helper modules carry the digest of what is bundled; no FMU imports a shared name
    import zipfile
    digests = set()
    for name in PYTHON_FMUS:
        with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
            entry = z.read("resources/slavemodule.txt").decode().strip()
            digest = entry.rsplit("_", 1)[1]
            digests.add(digest)
            tops = {n.split("/")[1].removesuffix(".py") for n in z.namelist()
                    if n.startswith("resources/") and n.count("/") >= 1}
            assert f"armcosim_models_{digest}" in tops and f"armcosim_fmu_support_{digest}" in tops
            assert "armcosim_models" not in tops and "armcosim_fmu_support" not in tops
    assert len(digests) == len(PYTHON_FMUS)   # each bundles its own slave script


_EXIT_PROBE = """
import sys
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
md = read_model_description(path)
d = extract(path)
for i in range(3):
""" + textwrap.indent(_CYCLE, "    ") + """
    f.terminate(); f.freeInstance()
print("cycles done")
"""


def test_no_use_after_free_at_process_exit(fmu_dir, tmp_path):
    # pythonfmu 0.7's library resets its PyState shared_ptr in its own destructor after the C++
    # static destructor has already freed it (docs/pythonfmu-notes.md, row 8): a write into freed
    # memory at every exit, which glibc reports only now and then ("corrupted double-linked list",
    # exit 134), so an exit-code test is intermittent. valgrind sees it every time: the oracle is
    # "no invalid access whose stack passes through the FMU's binaries". (valgrind's reports of
    # glibc's own strncmp on the loader's rpath are not in FMU code and are not counted.)
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed (it is on this project's machine image)")
    probe = tmp_path / "exit_probe.py"
    probe.write_text(_EXIT_PROBE)
    # this test's own interpreter (a venv's python is a symlink valgrind follows, and keeps the venv):
    # realpath() of it is the base interpreter, which on a new machine has no fmpy (issue 23)
    out = subprocess.run([valgrind, "-q", "--num-callers=30", sys.executable, str(probe),
                          str(fmu_dir / "EllipseTrajectory.fmu")],
                         capture_output=True, text=True, cwd=tmp_path, timeout=600,
                         env={**os.environ, "PYTHONMALLOC": "malloc"})
    assert out.returncode == 0, report(out)
    assert "cycles done" in out.stdout
    bad = [block for block in _valgrind_records(out.stderr)
           if block.startswith("Invalid") and ("binaries/linux64" in block or "pythonfmu" in block)]
    assert not bad, "\n\n".join(bad)


def _valgrind_records(stderr: str) -> list[str]:
    """valgrind's error records, one string each, without the ``==pid==`` prefixes."""
    blocks, current = [], []
    for line in stderr.splitlines():
        text = line.split("== ", 1)[1] if line.startswith("==") and "== " in line else line
        if text and not text.startswith(" ") and current:
            blocks.append("\n".join(current))
            current = []
        if text:
            current.append(text)
    if current:
        blocks.append("\n".join(current))
    return blocks
