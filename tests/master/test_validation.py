"""Every validation problem, table-driven: real scenario files, real FMUs, message and exit code.

Each case edits a valid base scenario; the test checks the problem through the API
(ScenarioError with the expected text, no FMU instantiated) and through
``armcosim validate`` (exit code 2, the same text on stderr).
"""
from __future__ import annotations

import pytest

from armcosim.cli import main
from armcosim.errors import ScenarioError, ScenarioWarning
from armcosim.master import check_scenario

pytestmark = [pytest.mark.fmu]

BASE = """\
description = "base"
[experiment]
start = 0.0
stop = 1.0
step = 0.1
algorithm = "jacobi"
[components.src]
fmu = "CSource.fmu"
[components.g]
fmu = "CGain.fmu"
parameters = { k = 2.0 }
[components.int]
fmu = "CIntegrator.fmu"
[[connections]]
from = "src.y"
to = "g.u"
[[connections]]
from = "g.y"
to = "int.u"
"""


def edit(old: str, new: str):
    return lambda s: s.replace(old, new, 1) if old in s else pytest.fail(f"{old!r} not in base")


def append(text: str):
    return lambda s: s + text


CASES = [
    # (id, edit of BASE, expected substrings of the problem)
    ("unknown-top-key", edit("[experiment]", "[experimnt]"),
     ["experimnt: unknown key (did you mean 'experiment'?)", "[experiment]: missing"]),
    ("unknown-component-key", edit("parameters = { k = 2.0 }", "parameter = { k = 2.0 }"),
     ["[components.g].parameter: unknown key (did you mean 'parameters'?)"]),
    ("unknown-experiment-key", edit("step = 0.1", "step = 0.1\nstepsize = 0.1"),
     ["[experiment].stepsize: unknown key (did you mean 'step'?)"]),
    ("unknown-connection-key", edit('to = "g.u"', 'too = "g.u"'),
     ["[[connections]] #1.too: unknown key (did you mean 'to'?)", "[[connections]] #1.to: missing"]),
    ("missing-fmu-file", edit('fmu = "CGain.fmu"', 'fmu = "NoSuchGain.fmu"'),
     ["[components.g].fmu: file 'NoSuchGain.fmu' not found; looked in:"]),
    ("unknown-component", edit('to = "int.u"', 'to = "integ.u"'),
     ["line 19: [[connections]] #2 (g.y -> integ.u).to: no component named 'integ' in 'integ.u' (did you mean 'int'?)"]),
    ("unknown-variable", edit('from = "g.y"', 'from = "g.yy"'),
     ["line 18: [[connections]] #2 (g.yy -> int.u).from: CGain.fmu (g) has no variable 'yy' (did you mean 'y'?)"]),
    ("unknown-parameter", edit("k = 2.0", "kk = 2.0"),
     ["[components.g].parameters.kk: CGain.fmu has no variable 'kk' (did you mean 'k'?)"]),
    ("output-as-target", edit('to = "int.u"', 'to = "int.y"'),
     ["int.y has causality 'output'; expected an input as a connection target"]),
    ("parameter-as-target", edit('to = "g.u"', 'to = "g.k"'),
     ["g.k has causality 'parameter'; expected an input as a connection target"]),
    ("input-as-source", edit('from = "g.y"', 'from = "g.u"'),
     ["g.u has causality 'input'; expected an output as a connection source"]),
    ("type-mismatch", edit('from = "src.y"', 'from = "src.odd"'),
     ["type mismatch: src.odd is Boolean, g.u is Real"]),
    ("unit-mismatch", lambda s: s.replace('fmu = "CIntegrator.fmu"', 'fmu = "CIntegratorMetre.fmu"')
     .replace('fmu = "CGain.fmu"', 'fmu = "CGainRad.fmu"'),
     ["unit mismatch: g.y is in 'rad', int.u expects 'm/s'"]),
    ("input-fed-twice", append('[[connections]]\nfrom = "src.y"\nto = "int.u"\n'),
     ["[[connections]] #3 (src.y -> int.u): input int.u is already fed by [[connections]] #2 (g.y -> int.u) (from g.y)"]),
    ("parameter-wrong-type", edit("k = 2.0", 'k = "four"'),
     ["[components.g].parameters.k: expected a float in [-100, 100] (min/max from modelDescription), got 'four'"]),
    ("parameter-above-max", edit("k = 2.0", "k = 1000.0"),
     ["[components.g].parameters.k: expected a float in [-100, 100] (min/max from modelDescription), got 1000.0"]),
    ("integer-parameter-float", edit('fmu = "CSource.fmu"', 'fmu = "CSource.fmu"\nparameters = { mode = 2.5 }'),
     ["[components.src].parameters.mode: expected an integer in [0, 10] (min/max from modelDescription), got 2.5"]),
    ("boolean-parameter-int", edit('fmu = "CSource.fmu"', 'fmu = "CSource.fmu"\nparameters = { enabled = 1 }'),
     ["[components.src].parameters.enabled: expected a boolean (true/false), got 1"]),
    ("output-as-parameter", edit("k = 2.0", "y = 2.0"),
     ["[components.g].parameters.y: 'y' has causality 'output'"]),
    ("event-outside", append('[[events]]\ntime = 5.0\nset = { "g.k" = 1.0 }\n'),
     ["[[events]] #1.time: expected a time within the experiment [0.0, 1.0] s, got 5.0"]),
    ("event-off-grid", append('[[events]]\ntime = 0.15\nset = { "g.k" = 1.0 }\n'),
     ["[[events]] #1.time: event time 0.15 is not a communication point", "nearest points: 0.1 and 0.2"]),
    ("event-not-tunable", append('[[events]]\ntime = 0.5\nset = { "src.fail_time" = 1.0 }\n'),
     ["cannot change src.fail_time during the run: it has causality 'parameter' and variability 'fixed'; "
      "expected a tunable parameter or an input that no connection feeds"]),
    ("event-on-connected-input", append('[[events]]\ntime = 0.5\nset = { "int.u" = 1.0 }\n'),
     ["cannot change int.u during the run: it is fed by [[connections]] #2 (g.y -> int.u) (from g.y)"]),
    ("event-unknown-variable-lists-what-events-set", append('[[events]]\ntime = 0.5\nset = { "g.label" = 1.0 }\n'),
     ["[[events]] #1.set.\"g.label\": CGain.fmu (g) has no variable 'label'; its tunable parameters and inputs: "]),
    ("event-value-out-of-range", append('[[events]]\ntime = 0.5\nset = { "g.k" = -500.0 }\n'),
     ["[[events]] #1.set.\"g.k\": expected a float in [-100, 100]"]),
    ("step-zero", edit("step = 0.1", "step = 0.0"), ["[experiment].step: expected a step > 0 s, got 0.0"]),
    ("step-negative", edit("step = 0.1", "step = -0.1"), ["expected a step > 0 s, got -0.1"]),
    ("stop-before-start", edit("stop = 1.0", "stop = -1.0"),
     ["[experiment].stop: expected stop > start = 0.0, got -1.0"]),
    ("step-does-not-divide", edit("step = 0.1", "step = 0.3"),
     ["[experiment].step: step 0.3 does not divide stop - start = 1.0 (ratio 3.33333333 is not an integer)",
      "e.g. 0.333333 (3 steps) or 0.25 (4 steps)"]),
    ("stop-missing", edit("stop = 1.0\n", ""), ["[experiment].stop: missing (required)"]),
    ("algorithm-unknown", edit('algorithm = "jacobi"', 'algorithm = "gauss_seidel"'),
     ["[experiment].algorithm: expected one of 'jacobi', 'gauss-seidel', 'jacobi-sampled', 'adaptive', got 'gauss_seidel' "
      "(did you mean 'gauss-seidel'?)"]),
    ("order-incomplete", edit('algorithm = "jacobi"', 'algorithm = "gauss-seidel"\norder = ["src", "g"]'),
     ["[experiment].order: expected every component once, missing: int"]),
    ("step-multiple-does-not-divide", edit('fmu = "CIntegrator.fmu"', 'fmu = "CIntegrator.fmu"\nstep_multiple = 3'),
     ["[components.int].step_multiple: step_multiple 3 does not divide the number of steps 10"]),
    ("output-interval-not-multiple", append("[output]\noutput_interval = 0.25\n"),
     ["[output].output_interval: expected a positive multiple of step 0.1, got 0.25"]),
    ("unknown-output-key", append('[output]\nvariable = ["g.y"]\n'),
     ["[output].variable: unknown key (did you mean 'variables'?)"]),
    ("unknown-event-key", append('[[events]]\ntime = 0.5\nset = { "g.k" = 1.0 }\nvalue = 1.0\n'),
     ["[[events]] #1.value: unknown key"]),
    ("output-variable-unknown", append('[output]\nvariables = ["g.yy"]\n'),
     ["[output].variables[1]: CGain.fmu (g) has no variable 'yy' (did you mean 'y'?)"]),
    ("summary-variable-unknown", append('[metadata]\nsummary = ["int.yy"]\n'),
     ["[metadata].summary[1]: CIntegrator.fmu (int) has no variable 'yy' (did you mean 'y'?)"]),
    # an algebraic loop of Reals is solved, not refused (tests/master/test_loops.py)
    ("not-toml", lambda s: s + "this is = = not toml\n", ["not valid TOML"]),
]


@pytest.mark.parametrize("case_id, change, expected", CASES, ids=[c[0] for c in CASES])
def test_validation_problem(fmu_dir, write_scenario, capsys, case_id, change, expected):
    path = write_scenario(change(BASE), name=f"{case_id}.toml")
    with pytest.raises(ScenarioError) as err:
        check_scenario(path)
    text = str(err.value)
    for piece in expected:
        assert piece in text, f"{piece!r} not in:\n{text}"
    assert err.value.path == str(path)
    assert all(p.startswith(f"{case_id}.toml: ") for p in err.value.problems)  # each problem names the file
    code = main(["validate", str(path)])
    captured = capsys.readouterr()
    assert code == 2
    for piece in expected:
        assert piece in captured.err
    assert "Traceback" not in captured.err
    code = main(["run", str(path), "--out", str(path.parent / "out")])
    assert code == 2
    assert not (path.parent / "out").exists()  # nothing ran


def test_base_scenario_is_valid(fmu_dir, write_scenario, capsys):
    path = write_scenario(BASE)
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("OK: s.toml: 3 components (src, g, int); 2 connections (2 scalar); jacobi")


def test_all_problems_reported_at_once(fmu_dir, write_scenario):
    text = (BASE.replace("step = 0.1", "step = 0.3").replace("k = 2.0", 'k = "x"')
            .replace('to = "int.u"', 'to = "int.y"') + '[[events]]\ntime = 9.0\nset = { "g.k" = 1.0 }\n')
    path = write_scenario(text)
    with pytest.raises(ScenarioError) as err:
        check_scenario(path)
    # load-time problems (step, event time) and those found against the modelDescriptions
    # (a parameter's type, a connection's causality) come in one report
    assert len(err.value.problems) == 4, err.value.problems
    assert "does not divide" in err.value.problems[0] and "expected a time within" in err.value.problems[1]
    assert "expected a float" in err.value.problems[2] and "expected an input" in err.value.problems[3]
    path.write_text(text.replace("step = 0.3", "step = 0.1").replace("time = 9.0", "time = 0.5"))
    with pytest.raises(ScenarioError) as err:
        check_scenario(path)
    assert len(err.value.problems) == 2
    assert "expected a float" in err.value.problems[0] and "expected an input" in err.value.problems[1]


def test_override_problems_are_named(fmu_dir, write_scenario, capsys, monkeypatch):
    path = write_scenario(BASE)
    with pytest.raises(ScenarioError) as err:
        check_scenario(path, set={"g.kk": 1.0, "nope.k": 1.0}, step=0.3)
    text = str(err.value)
    assert "override step: step 0.3 does not divide" in text
    assert "override set 'nope.k': no component named 'nope'" in text
    assert main(["run", str(path), "--set", "g.k", "--out", str(path.parent / "o")]) == 2
    assert "--set 'g.k': expected COMP.VAR=VALUE" in capsys.readouterr().err
    assert main(["validate", str(path), "--set", "g.kk=3"]) == 2
    assert "override g.kk: CGain.fmu has no variable 'kk' (did you mean 'k'?)" in capsys.readouterr().err
    # the heading names the file as it was given, for problems found against the FMUs as for the file's own
    monkeypatch.chdir(path.parent)
    for bad in (["--set", "g.kk=3"], ["--step", "0.3"]):
        assert main(["validate", path.name, *bad]) == 2
        assert capsys.readouterr().err.startswith(f"armcosim validate: error: {path.name}: 1 problem found:"), bad



def test_warnings_unitless_to_unit_and_undeclared_dependencies(fmu_dir, write_scenario, capsys, caplog):
    # CGain declares no units; CIntegratorMetre's input is in m/s: allowed, but worth a word.
    # CGainUndeclared's output has no ModelStructure dependencies: FMI says "every input".
    path = write_scenario(BASE.replace('fmu = "CIntegrator.fmu"', 'fmu = "CIntegratorMetre.fmu"'))
    with pytest.warns(ScenarioWarning, match="declares no unit"):
        system = check_scenario(path)
    unit = [w for w in system.warnings if "declares no unit" in w]
    assert [u.name for u in system.unfed] == ["g.bypass"]       # CGain's Boolean input, nothing feeds it
    assert unit == ["s.toml: line 17: [[connections]] #2 (g.y -> int.u): g.y declares no unit, int.u is in 'm/s'; the value "
                    "is passed unchanged: check that it is in 'm/s'"]
    assert main(["validate", str(path)]) == 0
    captured = capsys.readouterr()
    assert "armcosim validate: warning: s.toml: line 17: [[connections]] #2 (g.y -> int.u): g.y declares no unit" \
        in captured.err and "2 warnings (on stderr)" in captured.out
    # a connected output without declared dependencies
    path2 = write_scenario(BASE.replace('from = "g.y"', 'from = "g2.y"')
                           + '[components.g2]\nfmu = "CGainUndeclared.fmu"\n[[connections]]\nfrom = "src.y"\n'
                             'to = "g2.u"\n', name="undeclared.toml")
    with pytest.warns(ScenarioWarning):
        w2 = check_scenario(path2).warnings
    assert any("[components.g2] (CGainUndeclared.fmu): connected output y declares no dependencies" in w
               for w in w2), w2
    with pytest.warns(ScenarioWarning, match="input g.bypass is unfed"):
        base = check_scenario(write_scenario(BASE, name="base.toml"))
    assert [w for w in base.warnings if "unfed" not in w] == []


def test_line_numbers_connection_names_port_lists_and_missing_key_suggestions(fmu_dir, write_scenario):
    # line numbers counted by hand in BASE (1: description, 2: [experiment], 5: step, 11: g's
    # parameters, 17-19: the second [[connections]])
    text = (BASE.replace("step = 0.1", "stpe = 0.1")                  # 'stpe': the missing 'step', not 'stop'
            .replace('to = "int.u"', 'to = "int.zzz"').replace("k = 2.0", "k = 500.0"))
    path = write_scenario(text)
    with pytest.raises(ScenarioError) as err:
        check_scenario(path)
    assert "s.toml: line 5: [experiment].stpe: unknown key (did you mean 'step'?)" in str(err.value)
    # the checks against the FMUs, run on what could be built despite a file-level problem, say lines too
    both = write_scenario(BASE.replace("k = 2.0", "k = 500.0") + "\n[bogus]\n", name="u.toml")
    with pytest.raises(ScenarioError) as err:
        check_scenario(both)
    assert "u.toml: line 11: [components.g].parameters.k: expected a float in [-100, 100]" in str(err.value)
    assert "u.toml: line 21: bogus: unknown key" in str(err.value), str(err.value)
    ok = write_scenario(BASE.replace('to = "int.u"', 'to = "int.zzz"').replace("k = 2.0", "k = 500.0"),
                        name="t.toml")
    with pytest.raises(ScenarioError) as err:
        check_scenario(ok)
    text = str(err.value)
    assert "t.toml: line 11: [components.g].parameters.k: expected a float in [-100, 100]" in text
    # nothing close to 'zzz': the valid inputs are listed
    assert ("t.toml: line 19: [[connections]] #2 (g.y -> int.zzz).to: CIntegrator.fmu (int) has no variable "
            "'zzz'; its inputs: u") in text
    # a parameter with nothing close: the variables that may be set are listed
    far = write_scenario(BASE.replace("k = 2.0", "label = 2.0"), name="far.toml")
    with pytest.raises(ScenarioError) as err:
        check_scenario(far)
    assert ("far.toml: line 11: [components.g].parameters.label: CGain.fmu has no variable 'label'; its settable "
            "variables: u, k, bypass") in str(err.value), str(err.value)
