"""Sweep axes: the one grid syntax (count and step forms), tied variables, whole vectors,
the scenario file's [sweep] table, and user metrics from Python.

Oracles: a count grid's values are numpy.linspace's; a tied or whole-vector sweep's rows are
bit-identical to single runs of the scenario with the same values set by ``set=`` (the
independent path through ``run_scenario``); a user metric's column equals the metric
computed on that single run.  Integration runs are case 1 cut to 0.1 s (100 steps).
"""
from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import armcosim
from armcosim import sweep as sw
from armcosim.sweep.design import parse_grid

CASE1 = "fotouhi_case1.toml"
STOP = 0.1          # s: case 1 cut short; the metrics compared need only a few steps
P2 = "controller.p_hat[2]"


# --------------------------------------------------------------------------- unit: grid syntax


@pytest.mark.unit
@pytest.mark.parametrize("a, b, n", [(0.1, 0.7, 7), (25, 900, 36), (5, 60, 23), (-1.5, 2.25, 4), (3, 3, 1)])
def test_a_count_grid_is_numpy_linspace(a, b, n):
    vals = [p["x.y"] for p in sw.design({"x.y": f"{a}:{b}:n={n}"})]
    assert len(vals) == n
    # exactly linspace's doubles (== on floats: no rounding of our own on this form)
    assert vals == [float(v) for v in np.linspace(a, b, n)]


@pytest.mark.unit
def test_count_grid_of_integers_stays_integer_and_step_forms_agree():
    vals = [p["x.y"] for p in sw.design({"x.y": "0:100:n=5"})]
    assert vals == [0, 25, 50, 75, 100] and all(isinstance(v, int) for v in vals)
    assert all(isinstance(v, float) for v in (p["x.y"] for p in sw.design({"x.y": "0:10:n=4"})))
    explicit = [p["x.y"] for p in sw.design({"x.y": "150:200:step=10"})]
    assert explicit == [p["x.y"] for p in sw.design({"x.y": "150:200:10"})] == [150, 160, 170, 180, 190, 200]


@pytest.mark.unit
def test_a_vector_and_its_element_in_one_tie_is_named_as_such():
    with pytest.raises(sw.SweepSpecError) as ei:
        sw.design({"c.kp,c.kp[1]": "1:2:n=2"})
    assert ei.value.problems == ["--vary c.kp,c.kp[1]: c.kp and c.kp[1] set the same variable (a vector and its "
                                 "element); name each variable once in the tie"]
    with pytest.raises(sw.SweepSpecError) as ei:                       # across two axes: the other axis named
        sw.design({"c.kp": "[[1, 2]]", "c.kp[1]": "1:2:n=2"})
    assert "--vary c.kp[1]: c.kp[1] is also set by --vary c.kp; vary each variable once" in str(ei.value)


@pytest.mark.unit
def test_bad_grids_are_errors_naming_the_forms():
    with pytest.raises(sw.SweepSpecError) as ei:
        sw.design({"a.b": "1:2:n=0", "a.c": "1:2:n=2.5", "a.d": "1:2:k=3", "a.e": "2:1:step=0.5"})
    text = str(ei.value)
    assert len(ei.value.problems) == 4, text
    for part in ("1 <= N <= 1e6", "whole number of points", "expected a:b:n=N (N points) or a:b:step=S",
                 "step of the sign of b - a"):
        assert part in text, part
    # where the bare form used to be a count it is refused, never read as a step
    problems: list[str] = []
    assert parse_grid("25:900:36", "--kp-range", problems, bare_step=False) is None
    assert "write 25:900:n=36 for 36 points from 25 to 900, or 25:900:step=36 for a step of 36" in problems[0]
    assert parse_grid("25:900:n=36", "x", [], bare_step=False) == tuple(np.linspace(25, 900, 36))


# --------------------------------------------------------------------------- unit: ties and vectors


@pytest.mark.unit
def test_a_tied_axis_sets_every_variable_to_each_value():
    pts = sw.design({"c.kp[1],c.kp[2]": "25:100:n=4", "p.m_b": "[1, 2]"})
    assert len(pts) == 8
    assert [(p["c.kp[1]"], p["c.kp[2]"]) for p in pts[::2]] == [(25, 25), (50, 50), (75, 75), (100, 100)]
    assert pts == sw.design({("c.kp[1]", "c.kp[2]"): "25:100:n=4", "p.m_b": [1, 2]})   # Python: a tuple key
    # one value per variable: distributed
    pts = sw.design({"c.kp[1],c.kv[1]": "[[25, 5], [100, 10]]"})
    assert pts == [{"c.kp[1]": 25, "c.kv[1]": 5}, {"c.kp[1]": 100, "c.kv[1]": 10}]
    # a tied random axis: the same draw for both
    pts = sw.design({"p.m_a,p.m_b": "normal(2,0.1)x5"}, seed=3)
    assert all(p["p.m_a"] == p["p.m_b"] for p in pts) and len({p["p.m_a"] for p in pts}) == 5


@pytest.mark.unit
def test_a_variable_varied_twice_is_an_error():
    with pytest.raises(sw.SweepSpecError) as ei:
        sw.design({"c.kp[1],c.kp[2]": "1:2:n=2", "c.kp[1]": "[3]", "c.kv": "[[1, 2]]", "c.kv[2]": "[4]"})
    text = str(ei.value)
    assert "c.kp[1] is also set by --vary c.kp[1],c.kp[2]" in text
    assert "c.kv[2] is also set by --vary c.kv" in text
    with pytest.raises(sw.SweepSpecError, match="tied variables as NAME1,NAME2"):
        sw.parse_vary("c.kp[1],kp=1")
    assert sw.parse_vary("c.kp[1], c.kp[2]=25:100:n=4") == ("c.kp[1],c.kp[2]", "25:100:n=4")


@pytest.mark.unit
def test_whole_vectors_as_values():
    pts = sw.design({"c.kp": "[[25, 25], [100, 150]]"})
    assert pts == [{"c.kp": [25, 25]}, {"c.kp": [100, 150]}]
    assert sw.design({"c.kp": [(25, 25), [100, 150]]}) == pts
    with pytest.raises(sw.SweepSpecError, match="whole vectors"):
        sw.design({"c.kp": "[[25, [1]], [100, 150]]"})


# --------------------------------------------------------------------------- integration


def _final(result, name):
    return float(result.data[name][-1])


def final_p2(result) -> float:
    """A user metric (module level, so the process pool can pickle it by reference)."""
    return float(result[P2][-1])


def metric_fails_for_heavy_payloads(result) -> float:
    m_b = result.overrides["set"]["plant.m_b"]
    if m_b > 2.0:
        raise ZeroDivisionError("payload too heavy for this metric")
    return m_b


def metric_returns_a_vector(result):
    return result[P2]


@pytest.mark.integration
def test_tied_and_whole_vector_rows_equal_single_runs(fmu_dir, scenarios_dir):
    case1 = scenarios_dir / CASE1
    res = sw.sweep(case1, {"controller.kp[1],controller.kp[2]": "100:300:n=2",
                           "controller.kv": [[20, 20], [30, 25]]}, stop=STOP, workers=0, progress=False)
    assert res.failed == 0 and len(res) == 4
    # the table: one column per tied variable and per element of the whole vector
    for col in ("controller.kp[1]", "controller.kp[2]", "controller.kv[1]", "controller.kv[2]"):
        assert col in res.columns
    assert "controller.kv" not in res.columns
    assert list(res.column("controller.kp[1]")) == list(res.column("controller.kp[2]")) == [100, 100, 300, 300]
    assert list(res.column("controller.kv[2]")) == [20, 25, 20, 25]
    assert res.column("controller.kv").tolist() == [[20, 20], [30, 25], [20, 20], [30, 25]]   # (runs, k)
    for row in res.rows:
        one = armcosim.run_scenario(case1, stop=STOP, set={
            "controller.kp[1]": row["controller.kp[1]"], "controller.kp[2]": row["controller.kp[2]"],
            "controller.kv": [row["controller.kv[1]"], row["controller.kv[2]"]]})
        assert row[f"final:{P2}"] == _final(one, P2)           # bit-identical: the same run
    # the four runs differ (the gains did reach the controller)
    assert len(set(res.column(f"final:{P2}"))) == 4


@pytest.mark.integration
def test_ties_and_vectors_are_checked_before_the_first_run_also_in_dry_run(fmu_dir, scenarios_dir, tmp_path,
                                                                          capsys, refused_before_running):
    from armcosim import cli
    case1 = str(scenarios_dir / CASE1)
    args = ["sweep", case1, "--vary", "plant.m_a,plant.m_b=[3, -1]", "--vary", "controller.kp=[[1, 2, 3]]",
            "--out", str(tmp_path / "sw")]
    for err in refused_before_running(args, tmp_path / "sw"):
        assert "--vary plant.m_a: run 2 (plant.m_a = -1): expected a float >= 0" in err
        assert "--vary plant.m_b: run 2 (plant.m_b = -1): expected a float >= 0" in err
        assert "--vary controller.kp: run 1 gives 3 values [1, 2, 3], kp has 2 elements" in err
    assert cli.main(["sweep", case1, "--vary", "controller.kp=100:200:n=2", "--out", str(tmp_path / "v"),
                     "--dry-run"]) == 2
    assert "all of them together (--vary controller.kp[1],controller.kp[2]=SPEC)" in capsys.readouterr().err
    assert cli.main(["sweep", case1, "--vary", "controller.kp[1],controller.kp[2]=100:200:n=3",
                     "--out", str(tmp_path / "ok"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "3 runs" in out and "controller.kp[1] = 150, controller.kp[2] = 150" in out


@pytest.mark.integration
def test_a_tied_axis_given_lists_of_the_wrong_length_is_one_problem_naming_the_tie(fmu_dir, scenarios_dir,
                                                                                 tmp_path, capsys):
    from armcosim import cli
    case1 = str(scenarios_dir / CASE1)
    assert cli.main(["sweep", case1, "--vary", "controller.kp[1],controller.kp[2]=[[1, 2, 3], [4, 5, 6]]",
                     "--vary", "controller.kv=[[20, 20], [30]]", "--out", str(tmp_path / "sw"), "--dry-run"]) == 2
    err = capsys.readouterr().err
    # one line per run for the axis (not one per tied variable), saying what the tie expects
    assert err.count("--vary controller.kp[1],controller.kp[2]: run ") == 2, err
    assert ("--vary controller.kp[1],controller.kp[2]: run 1 gives 3 values [1, 2, 3] to 2 tied scalar variables; "
            "give one value for all of them or a list of one value per variable ([v1, v2])") in err
    assert "--vary controller.kp[1]: run" not in err and "--vary controller.kp[2]: run" not in err
    assert "run 2 gives 1 value [30], kv has 2 elements (kv[1], kv[2])" in err      # singular where it is one
    assert "Traceback" not in err
    # an Integer parameter given a grid with a non-whole point (all its values are floats then): how to get integers
    assert cli.main(["sweep", case1, "--vary", "plant.n_substeps=1:4:n=3", "--out", str(tmp_path / "i"),
                     "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert ("--vary plant.n_substeps: run 1 (plant.n_substeps = 1.0): expected an integer >= 1 (min from "
            "modelDescription), got 1.0 (a grid a:b:n=N gives integers only when a, b and every point are whole; "
            "write a:b:step=1 or a list of integers)") in err
    assert cli.main(["sweep", case1, "--vary", "plant.n_substeps=1:4:step=1", "--out", str(tmp_path / "i"),
                     "--dry-run"]) == 0
    assert "Traceback" not in err


_SWEEP_TABLE = """
[sweep]
seed = 4
[sweep.vary]
"controller.kp[1],controller.kp[2]" = "100:300:n=2"
"plant.m_b" = "normal(2,0.1)x2"
"""


@pytest.mark.integration
def test_the_scenario_files_sweep_table_is_the_default_design(fmu_dir, scenarios_dir, tmp_path):
    text = (scenarios_dir / CASE1).read_text()
    sc = tmp_path / "case1_sweep.toml"
    sc.write_text(text + _SWEEP_TABLE)
    armcosim.load_scenario(sc, fmu_path=[fmu_dir])        # the table is accepted by the loader
    res = sw.sweep(sc, stop=STOP, workers=0, fmu_path=[fmu_dir], progress=False)
    cli_like = sw.design({"controller.kp[1],controller.kp[2]": "100:300:n=2", "plant.m_b": "normal(2,0.1)x2"},
                         seed=4)
    assert [{k: r[k] for k in cli_like[0]} for r in res.rows] == cli_like
    assert res.failed == 0
    # --seed given wins over the file's seed
    points, _ = sw.runner.plan(sc, seed=5, fmu_path=[fmu_dir])
    assert points[0]["plant.m_b"] != cli_like[0]["plant.m_b"]
    # problems in the table name the file, the line and the key
    lines = text.count("\n") + 1
    sc.write_text(text + _SWEEP_TABLE.replace('"plant.m_b" = "normal(2,0.1)x2"', '"plant.m_b" = "normal(2,-1)x2"')
                  .replace("seed = 4", "sed = 4"))
    with pytest.raises(sw.SweepSpecError) as ei:
        sw.runner.plan(sc, fmu_path=[fmu_dir])
    assert f"case1_sweep.toml: line {lines + 2}: [sweep].sed: unknown key (did you mean 'seed'?)" in str(ei.value)
    sc.write_text(text + _SWEEP_TABLE.replace('"plant.m_b" = "normal(2,0.1)x2"', '"plant.m_b" = "normal(2,-1)x2"'))
    with pytest.raises(sw.SweepSpecError) as ei:
        sw.runner.plan(sc, fmu_path=[fmu_dir])
    assert f"case1_sweep.toml: line {lines + 5}: [sweep].vary.plant.m_b: normal(mu, sigma) needs sigma >= 0" \
        in str(ei.value)
    with pytest.raises(sw.SweepSpecError, match=r"nothing to vary: give --vary NAME=SPEC, or a \[sweep\] table"):
        sw.runner.plan(scenarios_dir / CASE1)


@pytest.mark.integration
def test_user_metrics_columns_and_per_row_errors(fmu_dir, scenarios_dir):
    case1 = scenarios_dir / CASE1
    res = sw.sweep(case1, {"plant.m_b": [1.5, 2.5]}, stop=STOP, workers=0, progress=False,
                   metrics={"p2_final": final_p2, "lam": lambda r: len(r.time),
                            "fragile": metric_fails_for_heavy_payloads, "vec": metric_returns_a_vector})
    cols = res.columns
    assert cols.index("p2_final") > cols.index(f"final:{P2}")            # after the built-in metrics
    assert list(res.column("p2_final")) == list(res.column(f"final:{P2}"))  # the same number, two ways
    assert list(res.column("lam")) == [101.0, 101.0]                      # 0 .. 0.1 s, every step
    light, heavy = res.rows
    assert light["fragile"] == 1.5 and math.isnan(heavy["fragile"])
    assert heavy["status"] == "failed" and "metric 'fragile': ZeroDivisionError: payload too heavy" in heavy["message"]
    for row in res.rows:       # a metric that returns no number fails its row, with the shape
        assert math.isnan(row["vec"]) and "metric 'vec': TypeError: expected a number (float), got ndarray of " \
                                          "shape (101,)" in row["message"]
    assert res.failed == 2 and heavy["p2_final"] == res.column(f"final:{P2}")[1]   # others still computed


@pytest.mark.integration
def test_user_metrics_on_the_process_pool(fmu_dir, scenarios_dir):
    case1 = scenarios_dir / CASE1
    with pytest.raises(sw.SweepSpecError) as ei:
        sw.sweep(case1, {"plant.m_b": [1.5, 2.5]}, stop=STOP, workers=2, metrics={"n": lambda r: 1.0})
    text = str(ei.value)
    assert "metrics['n']" in text and "cannot be sent to the process pool's workers" in text
    assert "workers=0" in text and "dask" in text
    with pytest.raises(sw.SweepSpecError, match="also a column of the table"):
        sw.sweep(case1, {"plant.m_b": [1.5]}, stop=STOP, workers=0, metrics={"plant.m_b": final_p2})
    pickle.dumps(final_p2)
    res = sw.sweep(case1, {"plant.m_b": [1.5, 2.5]}, stop=STOP, workers=2, progress=False,
                   metrics={"p2_final": final_p2})
    assert res.failed == 0, [r["message"] for r in res.rows]
    assert list(res.column("p2_final")) == list(res.column(f"final:{P2}"))


@pytest.mark.integration
@pytest.mark.extra("sweep", "distributed")
def test_user_metrics_on_dask_take_any_callable(fmu_dir, scenarios_dir):
    res = sw.sweep(scenarios_dir / CASE1, {"plant.m_b": [1.5, 2.5]}, stop=STOP, dask=1, progress=False,
                   metrics={"p2_final": lambda r: float(r[P2][-1])})
    assert res.failed == 0, [r["message"] for r in res.rows]
    assert list(res.column("p2_final")) == list(res.column(f"final:{P2}"))


@pytest.mark.unit
def test_both_commands_help_show_the_one_grid_syntax(capsys):
    from armcosim import cli
    from armcosim.sweep.design import GRID_FORMS
    for argv in (["sweep", "--help"], ["analyze", "sweep", "--help"]):
        with pytest.raises(SystemExit):
            cli.main(argv)
        out = capsys.readouterr().out
        for form in GRID_FORMS[:2]:                     # the count and step forms, word for word
            assert form in out, (argv, form)
    with pytest.raises(SystemExit):
        cli.main(["sweep", "--help"])
    out = capsys.readouterr().out
    assert GRID_FORMS[2] in out and "NAME1,NAME2=SPEC" in out and "metrics={" in out
