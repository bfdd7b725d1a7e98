"""Signal tables (issue 27): a CSV, a numpy structured array or a dict of arrays drives a component's inputs.

Oracles, independent of :func:`armcosim.scenario.signal_table.sample`: ``numpy.interp`` of the table at
each communication point (linear), the last row at or before it written out by hand (hold), and for the
integrator the explicit Euler sum ``x0 + h * sum(u(t_k))`` (CIntegrator is exact for inputs held over a
step). Values go through the built C FMUs (CGain ``y = k u``, CIntegrator ``x' = u``).
"""
from __future__ import annotations

import numpy as np
import pytest

import armcosim
from armcosim import cli
from armcosim.errors import ScenarioError

pytestmark = pytest.mark.integration

H, STOP = 0.01, 1.0
T = np.linspace(0.0, 1.0, 37)            # rows not on the grid: interpolation matters
U = np.sin(7.0 * T) + T


def _csv(path, header, rows):
    path.write_text(header + "\n" + "".join(",".join(repr(float(x)) for x in r) + "\n" for r in rows))
    return path


def _gain(write_scenario, inputs: str = 'inputs = { file = "u.csv" }', tail: str = ""):
    return write_scenario(f"""
        [experiment]
        stop = {STOP}
        step = {H}
        [components.g]
        fmu = "CGain.fmu"
        parameters = {{ k = 3.0 }}
        {inputs}
        [output]
        variables = ["g.u", "g.y"]
        {tail}
        """)


def test_linear_interpolation_through_the_fmu(fmu_dir, write_scenario, tmp_path):
    _csv(tmp_path / "u.csv", "time,u", zip(T, U))
    r = armcosim.run_scenario(_gain(write_scenario), fmu_path=[fmu_dir], progress=False)
    tk = np.arange(101) * H
    want = np.interp(tk, T, U)
    # 1e-13: the interpolation weights are formed as fmpy forms them ((t1 - t)/(t1 - t0)), np.interp otherwise
    np.testing.assert_allclose(r["g.u"], want, rtol=0, atol=1e-13)
    np.testing.assert_allclose(r["g.y"], 3.0 * want, rtol=0, atol=3e-13)
    assert r.metadata["stepping_loop"] == "python"
    assert r.metadata["input_tables"] == [{"component": "g", "source": "u.csv", "origin": "[components.g].inputs",
                                           "inputs": ["u"], "rows": 37, "interpolation": "linear"}]


def test_hold_and_a_step_at_a_time_given_twice(fmu_dir, write_scenario, tmp_path):
    # u steps from 1 to 5 at t = 0.5 (two rows): the later row holds from 0.5 on; linear elsewhere
    _csv(tmp_path / "u.csv", "time,u [1]" if False else "time,u", [(0, 0), (0.5, 1), (0.5, 5), (1, 6)])
    r = armcosim.run_scenario(_gain(write_scenario), fmu_path=[fmu_dir], progress=False)
    tk = np.arange(101) * H
    want = np.where(tk < 0.5 - 1e-12, 2 * tk, 5 + 2 * (tk - 0.5))
    np.testing.assert_allclose(r["g.u"], want, rtol=0, atol=1e-12)
    held = _gain(write_scenario, 'inputs = { file = "u.csv", interpolation = "hold" }')
    r = armcosim.run_scenario(held, fmu_path=[fmu_dir], progress=False)
    want = np.select([tk < 0.5 - 1e-12, tk < 1 - 1e-12], [0.0, 5.0], 6.0)
    assert r["g.u"].tolist() == want.tolist()


def test_integrator_sums_the_table(fmu_dir, write_scenario, tmp_path):
    _csv(tmp_path / "u.csv", "time,u", zip(T, U))
    path = write_scenario(f"""
        [experiment]
        stop = {STOP}
        step = {H}
        [components.i]
        fmu = "CIntegrator.fmu"
        inputs = {{ file = "u.csv" }}
        """)
    r = armcosim.run_scenario(path, fmu_path=[fmu_dir], progress=False)
    tk = np.arange(101) * H
    want = np.concatenate([[0.0], np.cumsum(H * np.interp(tk[:-1], T, U))])
    np.testing.assert_allclose(r["i.y"], want, rtol=0, atol=1e-12)    # 100 sums of ~1e-2: 1e-12 is ~1e3 ulps


def test_numpy_array_and_dict_from_python(fmu_dir, write_scenario, tmp_path):
    _csv(tmp_path / "u.csv", "time,u", zip(T, U))
    from_file = armcosim.run_scenario(_gain(write_scenario), fmu_path=[fmu_dir], progress=False)
    bare = _gain(write_scenario, inputs="")
    sc = armcosim.load_scenario(bare, fmu_path=[fmu_dir])
    arr = np.array(list(zip(T, U)), dtype=[("time", float), ("u", float)])
    for table in (arr, {"time": T, "u": U}):
        r = armcosim.run_scenario(armcosim.with_inputs(sc, {"g": table}), progress=False)
        assert r["g.y"].tobytes() == from_file["g.y"].tobytes()     # the same numbers: bit-identical


@pytest.mark.parametrize("header, rows, words", [
    ("time,v", [(0, 1)], ["column 'v'", "has no variable 'v'"]),
    ("time,y", [(0, 1)], ["column 'y'", "causality 'output'; expected an input"]),
    ("time,u", [(0, 1), (0.5, 2), (0.4, 3)], ["time goes back at row 3 (0.4 after 0.5)"]),
    ("time,u", [(0, 1), (0.5, float("nan"))], ["row 2 (time 0.5), column 'u': nan is not finite"]),
    ("time,u [m]", [(0, 1)], ["column 'u': in 'm', but g.u is in '(no unit)'"]),
    ("time,bypass", [(0, 0), (1, 0.5)], ["column 'bypass': 0.5 for a Boolean; expected 0 or 1"]),
])
def test_bad_tables_are_one_problem_each(fmu_dir, write_scenario, tmp_path, capsys, header, rows, words):
    _csv(tmp_path / "u.csv", header, rows)
    path = _gain(write_scenario)
    assert cli.main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "1 problem found" in err, err
    assert "line 8: [components.g].inputs" in err, err
    for w in words:
        assert w in err, err


def test_an_input_fed_twice_and_the_old_spelling(fmu_dir, write_scenario, tmp_path):
    _csv(tmp_path / "u.csv", "time,u", [(0, 1)])
    path = write_scenario(f"""
        [experiment]
        stop = {STOP}
        step = {H}
        [components.src]
        fmu = "CSource.fmu"
        [components.g]
        fmu = "CGain.fmu"
        inputs = {{ file = "u.csv" }}
        [[connections]]
        from = "src.y"
        to = "g.u"
        """)
    with pytest.raises(ScenarioError, match=r"input g.u is already fed by \[\[connections\]\] #1"):
        armcosim.check_scenario(path)
    path = write_scenario(f"""
        [experiment]
        stop = {STOP}
        step = {H}
        [components.g]
        fmu = "CGain.fmu"
        input = "u.csv"
        """)
    with pytest.raises(ScenarioError, match=r"unknown key \(did you mean 'inputs'\?\)"):
        armcosim.load_scenario(path)


def test_one_fmu_run_with_an_input_file_and_outputs(fmu_dir, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _csv(tmp_path / "u.csv", "time,u", zip(T, U))
    assert cli.main(["run", str(fmu_dir / "CGain.fmu"), "--input", "u.csv", "--outputs", "y", "--set", "CGain.k=2",
                     "--stop", "1", "--step", "0.01", "--out", "one", "--quiet"]) == 0
    r = armcosim.load_result(tmp_path / "one")
    assert r.columns == ["time", "CGain.y"]
    np.testing.assert_allclose(r["CGain.y"], 2.0 * np.interp(np.arange(101) * H, T, U), rtol=0, atol=2e-13)


def test_messages_name_the_file_as_written(fmu_dir, write_scenario, tmp_path, capsys):
    """One spelling of paths (issue 27): the table as the scenario writes it, as the scenario itself is named."""
    path = _gain(write_scenario, 'inputs = { file = "missing.csv" }')
    assert cli.main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "[components.g].inputs: missing.csv: cannot read the input signal table" in err, err
    assert str(tmp_path / "missing.csv") not in err, err
