"""Every signal at every moment of a command (issue 25): one line, 128 + signal, a run.json that says so.

Findings and their tests:

* Ctrl-C twice left run.json 'running' and printed ``armcosim run:`` with an empty message ->
  ``test_ctrl_c_twice_inside_a_step_ends_interrupted_with_one_line``;
* SIGHUP left 'running' with no message, SIGQUIT dumped core; after SIGTERM the FMU extraction
  folder stayed in TMPDIR -> ``test_sighup_sigquit_sigterm_while_stepping``;
* Ctrl-C during start-up or during ``plot`` printed an empty message (and SIGTERM/SIGHUP there
  ended the process with no word) -> ``test_a_signal_during_start_up_is_one_line``,
  ``test_a_signal_during_plot_is_one_line``;
* a signal while the final run.json was written was swallowed (exit 0) ->
  ``test_a_signal_while_the_final_run_json_is_written``;
* a SIGINT or SIGTERM after the command finished killed it by the default action ->
  ``test_a_signal_after_the_command_finished_does_not_kill_it``;
* ``--mat`` was skipped without a word on an interrupted run -> ``test_sighup_sigquit_sigterm_while_stepping``.

Signals are placed by observed state (a slave that signals its own process from inside
``do_step``, or a function of ours that runs at the moment in question), never by a sleep.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from armcosim.results import load
from testfmus.scenarios import scenario

pytestmark = [pytest.mark.fmu, pytest.mark.integration]

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def signal_fmu(fmu_dir):
    out = fmu_dir / "AmSignalTestSlave.fmu"
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f",
                    str(HERE / "py_slaves" / "am_signal_test_slave.py"), "-d", str(fmu_dir)],
                   check=True, capture_output=True)
    return out


def _env(tmp: Path) -> dict:
    tmp.mkdir(exist_ok=True)
    return {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "TMPDIR": str(tmp)}


def _cli(args, tmp: Path, *, child: str | None = None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "armcosim.cli", *args] if child is None else [sys.executable, "-c", child, *args]
    return subprocess.run(cmd, env=_env(tmp), capture_output=True, text=True, timeout=180)


def _slave(write_scenario, parameters: str, name: str = "s.toml") -> Path:
    return write_scenario(scenario(stop=1.0, step=0.01, components={"py": ("AmSignalTestSlave.fmu", parameters)}),
                          name)


def _status(out: Path) -> str:
    return json.loads((out / "run.json").read_text())["status"]


def test_ctrl_c_twice_inside_a_step_ends_interrupted_with_one_line(fmu_dir, signal_fmu, write_scenario, tmp_path):
    path = _slave(write_scenario, "signal_at = 0.3, signum = 2, repeat = 2")
    out = tmp_path / "twice"
    done = _cli(["run", str(path), "--out", str(out), "--no-progress"], tmp_path / "tmp")
    assert done.returncode == 130, done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert "interrupted by a second SIGINT (Ctrl-C)" in done.stderr and "fatal" not in done.stderr
    res = load(out)
    assert res.status == "interrupted" and "second SIGINT" in res.error
    # the rows before the step it landed in are all there and right (py.y = t)
    np.testing.assert_allclose(res["time"][-1], 0.3, rtol=1e-12)
    np.testing.assert_allclose(res["py.y"], res["time"], rtol=1e-12)
    assert list((tmp_path / "tmp").iterdir()) == []


@pytest.mark.parametrize("signum, name", [(1, "SIGHUP"), (3, "SIGQUIT"), (15, "SIGTERM")])
def test_sighup_sigquit_sigterm_while_stepping(fmu_dir, signal_fmu, write_scenario, tmp_path, signum, name):
    path = _slave(write_scenario, f"signal_at = 0.3, signum = {signum}")
    out = tmp_path / name
    done = _cli(["run", str(path), "--out", str(out), "--no-progress", "--mat"], tmp_path / "tmp")
    assert done.returncode == 128 + signum, done.stderr
    assert done.stderr.count("\n") == 1 and f"interrupted by {name} at t = 0.31 s" in done.stderr, done.stderr
    res = load(out)
    assert res.status == "interrupted" and res["time"][-1] == pytest.approx(0.31)
    # --mat was skipped without a word on an interrupted run (issue 25): now written, and said
    assert (out / "results.mat").is_file() and "(also results.mat)" in done.stderr
    assert list((tmp_path / "tmp").iterdir()) == [], "temporary / FMU extraction folders left behind"


_AT = """
import importlib, os, sys
m = importlib.import_module("{module}")
real = m.{function}
signum = int(sys.argv[1])
def hit(*a, **k):
    os.kill(os.getpid(), signum)
    return real(*a, **k)
m.{function} = hit
from armcosim.cli import main
sys.argv = ["armcosim", *sys.argv[2:]]
sys.exit(main())
"""


@pytest.mark.parametrize("signum, name", [(2, "SIGINT (Ctrl-C)"), (15, "SIGTERM"), (1, "SIGHUP")])
def test_a_signal_during_start_up_is_one_line(fmu_dir, signal_fmu, write_scenario, tmp_path, signum, name):
    """The signal arrives while the scenario is checked, before the run starts."""
    path = _slave(write_scenario, "signal_at = 10")
    out = tmp_path / "start"
    done = _cli([str(signum), "run", str(path), "--out", str(out), "--no-progress"], tmp_path / "tmp",
                child=_AT.format(module="armcosim.master", function="check_scenario"))
    assert done.returncode == 128 + signum, done.stderr
    assert done.stderr == f"armcosim run: interrupted by {name}\n"
    assert not (out / "run.json").exists()
    assert list((tmp_path / "tmp").iterdir()) == []


def test_a_signal_during_plot_is_one_line(fmu_dir, signal_fmu, write_scenario, tmp_path):
    path = _slave(write_scenario, "signal_at = 10")
    out = tmp_path / "run"
    assert _cli(["run", str(path), "--out", str(out), "--quiet"], tmp_path / "tmp").returncode == 0
    done = _cli(["2", "plot", str(out), "--vars", "py.y"], tmp_path / "tmp",
                child=_AT.format(module="armcosim.overlay", function="plot_variables"))
    assert done.returncode == 130, done.stderr
    assert done.stderr == "armcosim plot: interrupted by SIGINT (Ctrl-C)\n"


def test_a_signal_while_the_final_run_json_is_written(fmu_dir, signal_fmu, write_scenario, tmp_path):
    """SIGTERM as the final run.json is renamed into place: the run ends ok, the command says so and exits 143."""
    child = """
import os, signal, sys
import armcosim.results as r
real = r.write_run_json
def hit(directory, meta):
    if meta.get("status") != "running":
        os.kill(os.getpid(), signal.SIGTERM)
    return real(directory, meta)
r.write_run_json = hit
from armcosim.cli import main
sys.exit(main(sys.argv[1:]))
"""
    path = _slave(write_scenario, "signal_at = 10")
    out = tmp_path / "final"
    done = _cli(["run", str(path), "--out", str(out), "--no-progress", "--mat"], tmp_path / "tmp", child=child)
    assert done.returncode == 143, done.stderr
    assert done.stderr.count("\n") == 1 and "SIGTERM after the run finished" in done.stderr, done.stderr
    assert "complete (status ok)" in done.stderr
    res = load(out)
    assert res.status == "ok" and len(res.data) == 101 and (out / "results.mat").exists()
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]


def test_a_signal_after_the_command_finished_does_not_kill_it(fmu_dir, signal_fmu, write_scenario, tmp_path):
    """As the program: once the command is done, SIGINT/SIGTERM/SIGHUP cannot end it by the default action."""
    child = """
import os, signal, sys
from armcosim.cli import main
sys.argv = ["armcosim", *sys.argv[1:]]
code = main()
for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
    os.kill(os.getpid(), s)
print("still here", code)
"""
    path = _slave(write_scenario, "signal_at = 10")
    done = _cli(["run", str(path), "--out", str(tmp_path / "end"), "--quiet"], tmp_path / "tmp", child=child)
    assert done.returncode == 0 and done.stdout == "still here 0\n", (done.returncode, done.stderr)
    assert list((tmp_path / "tmp").iterdir()) == []
