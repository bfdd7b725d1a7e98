"""Unfed inputs (issue 24, finding 1): an input that no connection feeds and that the
scenario gives no value on purpose is named, one warning line each, by ``validate`` and
``run`` and in ``run.json``; ``--strict`` / ``strict=True`` makes them errors.

On the built FMUs (the session's ``fmu_dir``) and the shipped scenario files.
"""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest

import armcosim
from armcosim.cli import main
from armcosim.errors import ScenarioError, ScenarioWarning
from armcosim.master import check_scenario

pytestmark = [pytest.mark.integration]

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
CASE1 = (SCENARIOS / "fotouhi_case1.toml").read_text()


def _without(text: str, source: str, target: str) -> str:
    block = f'[[connections]]\nfrom = "{source}"\nto = "{target}"\n'
    assert block in text, (source, target)
    return text.replace(block, "")


@pytest.fixture
def case1_without(tmp_path, fmu_dir):
    """``case1_without(source, target, extra="") -> Path``: case 1 without that connection."""
    def make(source: str, target: str, extra: str = "") -> Path:
        p = tmp_path / "case1_cut.toml"
        p.write_text(_without(CASE1, source, target) + extra)
        return p
    return make


def _warning_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("armcosim validate: warning:")
            or ln.startswith("armcosim run: warning:")]


@pytest.mark.parametrize("source,target,names", [
    ("plant.ddphi", "controller.ddphi", ["controller.ddphi[1]", "controller.ddphi[2]"]),
    ("trajectory.dphi_d", "controller.dphi_d", ["controller.dphi_d[1]", "controller.dphi_d[2]"]),
])
def test_validate_names_each_unfed_element_and_strict_refuses(case1_without, capsys, source, target, names):
    path = case1_without(source, target)
    assert main(["validate", str(path)]) == 0
    captured = capsys.readouterr()
    lines = _warning_lines(captured.err)
    assert len(lines) == 2, captured.err
    for name, line in zip(names, lines):
        # component, input element and the value it keeps (AdaptiveComputedTorque's start 0)
        assert f"input {name} is unfed: no connection feeds it" in line, line
        assert "it keeps its start value 0 from AdaptiveComputedTorque.fmu" in line, line
    assert "2 of them unfed inputs" in captured.out, captured.out
    assert main(["validate", "--strict", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"armcosim validate: error: {path}: 2 problems found:"), err
    assert all(f"input {n} is unfed" in err for n in names), err
    with pytest.raises(ScenarioError) as info:
        check_scenario(path, strict=True)
    assert [p.split(": input ")[1].split(" ")[0] for p in info.value.problems] == names


def test_run_lists_unfed_inputs_in_run_json_and_strict_run_writes_nothing(case1_without, tmp_path, capsys):
    path = case1_without("plant.ddphi", "controller.ddphi")
    out = tmp_path / "run"
    assert main(["run", str(path), "--stop", "0.01", "--out", str(out), "--no-progress", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert [ln.split(" is unfed")[0].rsplit(" ", 1)[1] for ln in _warning_lines(captured.err)] == \
        ["controller.ddphi[1]", "controller.ddphi[2]"], captured.err
    meta = json.loads((out / "run.json").read_text())
    assert meta["unfed_inputs"] == [{"input": "controller.ddphi[1]", "keeps": "0"},
                                    {"input": "controller.ddphi[2]", "keeps": "0"}]
    strict_out = tmp_path / "strict"
    assert main(["run", str(path), "--stop", "0.01", "--out", str(strict_out), "--strict", "--no-progress"]) == 2
    assert "input controller.ddphi[1] is unfed" in capsys.readouterr().err
    assert not (strict_out / "results.csv").exists()
    with pytest.raises(ScenarioError, match=r"input controller\.ddphi\[2\] is unfed"):
        armcosim.run_scenario(path, stop=0.01, strict=True)


def test_wired_run_json_has_no_unfed_inputs(tmp_path, fmu_dir):
    armcosim.run_scenario(SCENARIOS / "fotouhi_case1.toml", stop=0.005, out=tmp_path / "r", progress=False)
    assert json.loads((tmp_path / "r" / "run.json").read_text())["unfed_inputs"] == []


def test_a_value_given_on_purpose_is_not_unfed(case1_without, tmp_path):
    # a start value in the scenario's parameters, an override, or an event: all deliberate
    cut = _without(CASE1, "plant.ddphi", "controller.ddphi")
    given = cut.replace('"gamma0[1]" = 400.0', '"gamma0[1]" = 400.0\nddphi = [0.0, 0.0]')
    p = tmp_path / "given.toml"
    p.write_text(given)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioWarning)
        assert check_scenario(p, strict=True).unfed == ()
        override = case1_without("plant.ddphi", "controller.ddphi")
        assert check_scenario(override, set={"controller.ddphi": [0.0, 0.0]}, strict=True).unfed == ()
    by_event = case1_without("plant.ddphi", "controller.ddphi",
                             '\n[[events]]\ntime = 0.5\nset = { "controller.ddphi[1]" = 0.0 }\n')
    with pytest.warns(ScenarioWarning) as seen:
        system = check_scenario(by_event)
    assert [u.name for u in system.unfed] == ["controller.ddphi[2]"]
    assert len([w for w in seen if "unfed" in str(w.message)]) == 1


def test_sweep_strict_refuses_before_any_run(case1_without):
    from armcosim.sweep.runner import plan
    path = case1_without("trajectory.dphi_d", "controller.dphi_d")
    with pytest.raises(ScenarioError, match=r"controller\.dphi_d\[1\] is unfed"):
        plan(path, {"controller.kp[1]": "100:200:n=2"}, strict=True)
    with pytest.warns(ScenarioWarning, match="unfed"):
        points, _ = plan(path, {"controller.kp[1]": "100:200:n=2"})
    assert len(points) == 2


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_scenarios_are_fully_fed_and_warn_nothing(path, fmu_dir):
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioWarning)       # no warning at all, unfed or other
        system = check_scenario(path, strict=True)
    assert system.unfed == ()


def test_an_input_a_signal_table_drives_is_fed(case1_without, tmp_path, capsys):
    # armcosim run FILE --input COMP=TABLE (and --strict): the table feeds controller.ddphi
    path = case1_without("plant.ddphi", "controller.ddphi")
    table = tmp_path / "ddphi.csv"
    table.write_text("time,ddphi[1],ddphi[2]\n0,0,0\n1,0,0\n")
    out = tmp_path / "run"
    assert main(["run", str(path), "--input", f"controller={table}", "--stop", "0.01", "--strict",
                 "--out", str(out), "--no-progress", "--quiet"]) == 0
    assert "unfed" not in capsys.readouterr().err
    assert json.loads((out / "run.json").read_text())["unfed_inputs"] == []

