"""Scenario loader details, API hygiene (unknown kwargs, no mutable defaults), CLI dispatcher and output."""
from __future__ import annotations

import inspect
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import armcosim
from armcosim import cli
from armcosim.errors import ScenarioError
from armcosim.results import load
from armcosim.scenario import load_scenario, parse_override_value

DOCS = Path(__file__).resolve().parents[2] / "docs" / "scenario-format.md"


@pytest.mark.unit
def test_vector_shorthand_and_origins(write_scenario, tmp_path):
    (tmp_path / "X.fmu").write_bytes(b"")  # existence is all load_scenario checks
    path = write_scenario("""
[experiment]
stop = 1
step = 0.25
[components.c]
fmu = "X.fmu"
parameters = { kp = [1, 2.5], "a.b" = true }
[[events]]
time = 0.5
set = { "c.kp" = [3, 4] }
[[events]]
time = 0.25
set = { "c.x" = "s" }
""")
    sc = load_scenario(path, set={"c.kp": [9, 9]})
    ps = {s.variable: (s.value, s.origin) for s in sc.component("c").parameters}
    assert ps == {"a.b": (True, "[components.c].parameters.a.b"), "kp[1]": (9, "override c.kp[1]"),
                  "kp[2]": (9, "override c.kp[2]")}
    assert sc.experiment.n_steps == 4 and sc.experiment.time(3) == 0.75
    assert [e.index for e in sc.events] == [1, 2]  # sorted by time
    assert [(s.variable, s.value) for s in sc.events[1].settings] == [("kp[1]", 3), ("kp[2]", 4)]
    assert dict(sc.overrides) == {"set": {"c.kp": [9, 9]}}


@pytest.mark.unit
def test_parse_override_value():
    assert parse_override_value("3") == 3 and parse_override_value("3.0") == 3.0
    assert parse_override_value("true") is True and parse_override_value("[1, 2]") == [1, 2]
    assert parse_override_value("abc") == "abc" and parse_override_value('"a b"') == "a b"


@pytest.mark.unit
def test_public_functions_reject_unknown_keywords_and_have_no_mutable_defaults():
    from armcosim.master import Execution, check_scenario, resolve, run_scenario
    for fn in (run_scenario, check_scenario, load_scenario, resolve, Execution.__init__):
        sig = inspect.signature(fn)
        assert not any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()), fn
        for p in sig.parameters.values():
            assert not isinstance(p.default, (list, dict, set)), (fn, p.name)
    with pytest.raises(TypeError, match="stpo"):
        run_scenario("x.toml", stpo=1.0)


@pytest.mark.unit
def test_documented_example_has_only_known_keys(tmp_path, monkeypatch):
    text = DOCS.read_text()
    example = re.search(r"## A complete example\n\n```toml\n(.*?)```", text, re.S).group(1)
    tomllib.loads(example)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("ARMCOSIM_FMU_PATH", raising=False)
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "example.toml"
    path.write_text(example)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    # the only problems are the FMU files, which this test does not provide
    assert err.value.problems and all("not found; looked in" in p for p in err.value.problems)


@pytest.mark.unit
def test_missing_subcommand_module_says_not_available(monkeypatch, capsys):
    monkeypatch.setattr(cli, "COMMANDS", cli.COMMANDS + [("frobnicate", "armcosim.no_such_module")])
    assert cli.main(["frobnicate", "x"]) == 1
    err = capsys.readouterr().err
    assert "armcosim frobnicate: not available: module armcosim.no_such_module cannot be imported" in err


@pytest.mark.unit
def test_lazy_package_exports():
    assert armcosim.run_scenario is armcosim.master.run_scenario
    with pytest.raises(AttributeError):
        armcosim.nothing_here


@pytest.mark.fmu
def test_cli_run_summary_uses_metadata_summary_and_writes_run_folder(fmu_dir, write_scenario, tmp_path, capsys):
    path = write_scenario("""
[experiment]
stop = 1.0
step = 0.1
[components.src]
fmu = "CSource.fmu"
[components.int]
fmu = "CIntegrator.fmu"
[[connections]]
from = "src.y"
to = "int.u"
[metadata]
summary = ["int.y"]
owner = { anything = [1, 2] }
""")
    out = tmp_path / "run"
    assert cli.main(["run", str(path), "--out", str(out), "--set", "src.slope=2.0"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"final values at t = 1 s:\n  int\.y = 0\.9\n", text), text
    res = load(out)
    assert res.columns == ["time", "src.y", "src.steps", "src.odd", "int.y"] and not res.partial
    np.testing.assert_allclose(res["int.y"][-1], 0.9, rtol=1e-12)
    meta = res.metadata
    assert meta["overrides"] == {"set": {"src.slope": 2.0}}
    assert meta["metadata"]["owner"] == {"anything": [1, 2]}
    assert set(meta["components"]["src"]) >= {"fmu", "sha256", "guid", "modelName", "generationTool", "time_s"}
    assert set(meta["versions"]) == {"armcosim", "fmpy", "numpy", "python", "scipy", "pythonfmu", "control", "matplotlib"}
    assert meta["columns"] == res.columns and meta["partial"] is False
    assert cli.main(["run", str(path), "--out", str(out), "--quiet", "--overwrite"]) == 0
    assert capsys.readouterr().out == ""


@pytest.mark.fmu
def test_cli_inspect(fmu_dir, capsys):
    assert cli.main(["inspect", str(fmu_dir / "CGain.fmu")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^k\s+parameter\s+tunable\s+Real\s+1 \[-100\.\.100\]", out, re.M), out
    assert "  y <- u, bypass" in out
    assert cli.main(["inspect", "CGainUndeclared.fmu"]) == 0  # found on ARMCOSIM_FMU_PATH
    assert "y <- not declared: may depend on every input (u, bypass)" in capsys.readouterr().out
    assert cli.main(["inspect", "Nope.fmu"]) == 2
