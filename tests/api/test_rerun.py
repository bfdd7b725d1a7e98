"""run.json records what reruns a run; ``armcosim run RUN/run.json`` reruns it bit-identically."""
from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import read_model_description

from armcosim import cli

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "fotouhi_case1.toml"

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def first_run(fmu_dir, tmp_path_factory):
    """Case 1 for 0.3 s with two overrides, run by the armcosim command as a user runs it."""
    out = tmp_path_factory.mktemp("rerun") / "first"
    done = subprocess.run([sys.executable, "-m", "armcosim.cli", "run", str(CASE1), "--stop", "0.3",
                           "--set", "controller.alpha=0.8", "--set", "plant.m_b=2.2", "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=300, env={**os.environ})
    assert done.returncode == 0, done.stderr
    return out


def test_run_json_records_what_reruns_it(first_run):
    meta = json.loads((first_run / "run.json").read_text())
    assert meta["rerun"]["scenario_text"] == CASE1.read_text()
    assert meta["overrides"] == {"stop": 0.3, "set": {"controller.alpha": 0.8, "plant.m_b": 2.2}}
    assert meta["argv"][1:] == ["run", str(CASE1), "--stop", "0.3", "--set", "controller.alpha=0.8", "--set",
                                "plant.m_b=2.2", "--out", str(first_run), "--quiet"]
    # every parameter, as set (scenario, override) or as the modelDescription starts it
    # (checked against fmpy's reading of the FMU, not ours)
    plant = meta["parameters"]["plant"]
    assert plant["m_b"] == 2.2 and plant["m_a"] == 4.0 and plant["phi0[2]"] == 1.8456920838112136
    md = read_model_description(meta["components"]["plant"]["fmu"])
    params = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    assert set(params) <= set(plant)
    untouched = [n for n in params if n not in ("m_b", "m_a") and not n.startswith(("phi0", "dphi0"))]
    given = {"l1", "l2", "lc1", "lc2", "m1", "m2", "I1", "I2", "g", "n_substeps"}
    for n in untouched:
        if n not in given:
            assert float(plant[n]) == float(params[n]), n
    assert meta["parameters"]["controller"]["alpha"] == 0.8
    for lib in ("numpy", "scipy", "fmpy", "pythonfmu", "control"):
        assert meta["versions"][lib] == importlib.metadata.version(lib), lib
    assert set(meta["platform"]) >= {"system", "machine", "python", "platform"}
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0 and Path(meta["git"]["checkout"] or "/nonexistent").resolve() == ROOT.resolve():
        assert meta["git"]["commit"] == head.stdout.strip() and isinstance(meta["git"]["dirty"], bool)
    assert meta["units"]["plant.phi[1]"] == "rad" and meta["units"]["controller.tau[2]"] == "N.m"
    assert set(meta["units"]) == set(meta["columns"])


def test_rerun_from_run_json_is_bit_identical(first_run, tmp_path, capsys):
    assert cli.main(["run", str(first_run / "run.json"), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert (tmp_path / "again" / "results.csv").read_bytes() == (first_run / "results.csv").read_bytes()
    meta = json.loads((tmp_path / "again" / "run.json").read_text())
    assert meta["overrides"] == {"stop": 0.3, "set": {"controller.alpha": 0.8, "plant.m_b": 2.2}}
    # and a rerun of the rerun (its run.json records the same text and overrides)
    assert cli.main(["run", str(tmp_path / "again"), "--out", str(tmp_path / "third"), "--quiet"]) == 0
    assert (tmp_path / "third" / "results.csv").read_bytes() == (first_run / "results.csv").read_bytes()


def test_rerun_with_a_change_on_top(first_run, tmp_path):
    assert cli.main(["run", str(first_run / "run.json"), "--set", "plant.m_b=2.0", "--out", str(tmp_path / "c"),
                     "--quiet"]) == 0
    meta = json.loads((tmp_path / "c" / "run.json").read_text())
    assert meta["overrides"]["set"] == {"controller.alpha": 0.8, "plant.m_b": 2.0}
    assert (tmp_path / "c" / "results.csv").read_bytes() != (first_run / "results.csv").read_bytes()


def test_rerun_after_the_scenario_file_was_edited_says_which_text_it_runs(fmu_dir, tmp_path, capsys):
    # a rerun runs the text run.json recorded; a user who edited the file since is told so (one note line)
    sc = tmp_path / "case1.toml"
    sc.write_text(CASE1.read_text())
    assert cli.main(["run", str(sc), "--stop", "0.01", "--out", str(tmp_path / "a"), "--quiet"]) == 0
    assert cli.main(["run", str(tmp_path / "a"), "--out", str(tmp_path / "same")]) == 0
    assert "has changed since" not in capsys.readouterr().err               # unchanged: no note
    sc.write_text(CASE1.read_text().replace("stop = 12.566", "stop = 1.0"))
    assert cli.main(["run", str(tmp_path / "a"), "--out", str(tmp_path / "b")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"armcosim run: note: {sc} has changed since that run; rerunning the scenario text" in err
    assert (tmp_path / "b" / "results.csv").read_bytes() == (tmp_path / "a" / "results.csv").read_bytes()


def test_rerun_refuses_a_changed_fmu(fmu_dir, tmp_path, capsys):
    fmus = tmp_path / "fmus"
    shutil.copytree(fmu_dir, fmus)
    sc = tmp_path / "case1.toml"
    sc.write_text(CASE1.read_text())
    assert cli.main(["run", str(sc), "--stop", "0.01", "--fmu-path", str(fmus), "--out", str(tmp_path / "a"),
                     "--quiet"]) == 0
    meta = json.loads((tmp_path / "a" / "run.json").read_text())
    plant_fmu = Path(meta["components"]["plant"]["fmu"])
    assert plant_fmu.parent == fmus.resolve()
    plant_fmu.write_bytes(plant_fmu.read_bytes() + b"\0")
    capsys.readouterr()
    assert cli.main(["run", str(tmp_path / "a" / "run.json"), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "component 'plant'" in err and "has changed since the run" in err and "Traceback" not in err


def test_rerun_of_a_run_json_without_the_record_says_so(tmp_path, capsys):
    (tmp_path / "run.json").write_text(json.dumps({"scenario": {"path": "x.toml"}, "status": "ok"}))
    assert cli.main(["run", str(tmp_path / "run.json"), "--out", str(tmp_path / "b")]) == 2
    assert "has no scenario text" in capsys.readouterr().err


def test_mat_output_holds_the_columns_and_units(first_run, tmp_path):
    from scipy.io import loadmat

    from armcosim.results import load
    out = tmp_path / "m"
    assert cli.main(["run", str(first_run / "run.json"), "--mat", "--out", str(out), "--quiet"]) == 0
    m = loadmat(str(out / "results.mat"))
    names = [str(x[0]) for x in m["names"].ravel()]
    units = [str(x[0]) if x.size else "" for x in m["units"].ravel()]
    r = load(out)
    assert names == r.columns and m["data"].shape == (len(r.data), len(names))
    for j, n in enumerate(names):
        assert (m["data"][:, j] == r.data[n]).all(), n         # the same doubles as results.csv
    assert units[names.index("plant.phi[1]")] == "rad" and units[0] == "s"
    assert str(m["status"][0]) == "ok"


@pytest.mark.parametrize("overrides, said", [
    ("x", "'overrides': expected a table"),
    ({"set": [1]}, "'overrides.set': expected dict, got list [1]"),
    ({"stop": "2"}, "'overrides.stop': expected int or float, got str '2'"),
    ({"stpo": 2.0}, "'overrides.stpo': not something a run records"),
])
def test_rerun_refuses_hand_edited_overrides_of_the_wrong_kind(first_run, tmp_path, capsys, overrides, said):
    """A rerun that dropped an override it cannot read would be another run, reported as the same one
    (issue 25: 'x' and {"set": [1]} were silently ignored): refused, naming the key, in one line."""
    meta = json.loads((first_run / "run.json").read_text())
    assert meta["overrides"]["set"]                     # the first run has overrides to lose
    meta["overrides"] = overrides
    edited = tmp_path / "edited"
    edited.mkdir()
    (edited / "run.json").write_text(json.dumps(meta))
    capsys.readouterr()
    assert cli.main(["run", str(edited / "run.json"), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert said in err and "Traceback" not in err, err
    assert not (tmp_path / "b" / "results.csv").exists()
