"""The Python API given arguments of the wrong kind (issue 25): our error, in the user's words.

Finding: with_parameters, with_experiment, sweep and compare raised internal ``AttributeError`` /
``ValueError`` naming internals ('str' object has no attribute 'overrides', dictionary update
sequence element #0 ...); load_scenario and run_scenario a bare pathlib ``TypeError``.
Test: ``test_wrong_argument_kinds_raise_argument_error_naming_call_and_argument``.

Finding: a Python sweep from a script on stdin (``python3 - <<EOF``) reported every run as a
worker crash. Test: ``test_a_pool_sweep_from_a_script_on_stdin_runs``.

Finding (seen on the way): once anything imported ``armcosim/overlay.py``, ``armcosim.overlay``
was that module ("'module' object is not callable").
Test: ``test_overlay_stays_the_function_once_its_module_is_imported``.
"""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

import armcosim
from armcosim import api
from armcosim.errors import ArgumentError, ArmCosimError

CASE1 = "fotouhi_case1.toml"


@pytest.fixture(scope="module")
def loaded(fmu_dir, scenarios_dir):
    sc = armcosim.load_scenario(scenarios_dir / CASE1)
    return sc, armcosim.run_scenario(armcosim.with_experiment(sc, stop=0.01))


@pytest.mark.integration
def test_wrong_argument_kinds_raise_argument_error_naming_call_and_argument(loaded, scenarios_dir, tmp_path):
    sc, r = loaded
    path = str(scenarios_dir / CASE1)
    cases = [
        (lambda: armcosim.load_scenario(123), "load_scenario: path: expected a path", "an int 123"),
        (lambda: armcosim.with_parameters(sc, "plant.m_b=2"), "with_parameters: values: expected a mapping",
         "a str 'plant.m_b=2'"),
        (lambda: armcosim.with_parameters(sc, {1: 2}), "with_parameters: values: keys must be names", "an int 1"),
        (lambda: armcosim.with_parameters(path, {"plant.m_b": 2.0}), "with_parameters: scenario: expected a Scenario",
         "load it first: armcosim.load_scenario("),
        (lambda: armcosim.with_experiment(path, stop=1.0), "with_experiment: scenario: expected a Scenario", "a str"),
        (lambda: armcosim.run_scenario(123), "run_scenario: scenario: expected a path", "an int 123"),
        (lambda: armcosim.run_scenario(sc, set=[("plant.m_b", 2.0)]), "run_scenario: set: expected a mapping",
         "a list"),
        (lambda: armcosim.run_scenario(sc, out=3), "run_scenario: out: expected a path", "an int 3"),
        (lambda: api.sweep(sc, {"controller.alpha": "[0.5]"}, workers=0), "sweep: scenario: expected the scenario "
         "file's path", "got a Scenario object"),
        (lambda: api.sweep(path, ["controller.alpha"], workers=0), "sweep: vary: expected a mapping", "a list"),
        (lambda: armcosim.overlay(r, ["plant.phi[1]"], out=tmp_path / "o"), "overlay: results: expected a list",
         "write [result]"),
        (lambda: armcosim.compare(r, 1), "compare: b: expected a SimulationResult", "an int 1"),
        (lambda: armcosim.compare(r, r, "plant.phi[1]"), "compare: names: expected a list of names",
         "write ['plant.phi[1]']"),
    ]
    for call, head, got in cases:
        with pytest.raises(ArgumentError) as err:
            call()
        assert isinstance(err.value, (ArmCosimError, TypeError))
        text = str(err.value)
        assert text.startswith(head) and got in text and "\n" not in text, text
        assert "attribute" not in text and "object is not" not in text, text


@pytest.mark.unit
def test_overlay_stays_the_function_once_its_module_is_imported():
    """Importing armcosim/overlay.py set the package attribute armcosim.overlay to the module."""
    import importlib

    importlib.import_module("armcosim.overlay")
    assert callable(armcosim.overlay) and armcosim.overlay is api.overlay


@pytest.mark.integration
def test_a_pool_sweep_from_a_script_on_stdin_runs(fmu_dir, scenarios_dir):
    """Spawned workers re-ran __main__ from '<stdin>' (no such file) and died: every run 'a crash inside an FMU?'."""
    script = f"""
from armcosim import api
r = api.sweep({str(scenarios_dir / CASE1)!r}, {{"controller.alpha": "[0.5, 0.6]"}}, stop=0.01, workers=2,
              progress=False)
print(sorted((row["controller.alpha"], row["status"]) for row in r.rows))
def peak(res):
    return 1.0
try:
    api.sweep({str(scenarios_dir / CASE1)!r}, {{"controller.alpha": "[0.5]"}}, metrics={{"peak": peak}}, stop=0.01,
              workers=2, progress=False)
except Exception as e:
    print(type(e).__name__, str(e).splitlines()[-1])
"""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run([sys.executable, "-"], input=script, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "[(0.5, 'ok'), (0.6, 'ok')]", done.stdout + done.stderr
    assert lines[1].startswith("SweepSpecError") and "a script on stdin" in lines[1] and "workers=0" in lines[1]
