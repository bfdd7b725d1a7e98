"""What plot says about what it is given (issue 25).

* ``plot`` said nothing about a results.csv cut short (a finished run whose file lost rows) ->
  ``test_plot_says_a_results_csv_cut_short``;
* ``--vars`` could not name a matrix element ``a.m[1,2]`` (the comma split it) ->
  ``test_vars_names_a_matrix_element``.
"""
from __future__ import annotations

import numpy as np
import pytest

from armcosim.cli import main
from armcosim.overlay import parse_groups
from armcosim.results import SimulationResult, load

pytestmark = pytest.mark.unit


def _run(tmp_path, columns):
    n = 11
    data = np.empty(n, dtype=[("time", np.float64)] + [(c, np.float64) for c in columns])
    data["time"] = np.linspace(0.0, 1.0, n)
    for j, c in enumerate(columns):
        data[c] = (j + 1) * data["time"]
    out = tmp_path / "run"
    SimulationResult(data=data, metadata={"status": "ok", "scenario": {"path": "x.toml"}}).save(out)
    return out


def test_plot_says_a_results_csv_cut_short(tmp_path, capsys):
    out = _run(tmp_path, ["a.y"])
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    (out / "results.csv").write_text("".join(lines[:-4]))           # 3 whole rows gone: a copy cut short
    res = load(out)
    assert res.partial and res.state == "cut short" and "holds 7 of the 11 rows" in res.error
    assert main(["plot", str(out), "--vars", "a.y"]) == 0
    err = capsys.readouterr().err
    assert "partial run (cut short): results.csv is cut short: it holds 7 of the 11 rows run.json records" in err


def test_vars_names_a_matrix_element(tmp_path, capsys):
    assert parse_groups("a.m[1,2],b;a.m[2,1]") == [["a.m[1,2]", "b"], ["a.m[2,1]"]]
    out = _run(tmp_path, ["a.m[1,1]", "a.m[1,2]"])
    assert main(["plot", str(out), "--vars", "a.m[1,2]"]) == 0, capsys.readouterr().err
    assert sorted(p.name for p in (out / "plots").glob("*.png")) == ["a.m[1,2].png"]
