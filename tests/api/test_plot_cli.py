"""``armcosim plot``: paper figures named for the case that ran, only those whose columns were
recorded, units on every axis; chosen variables of several runs overlaid."""
from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from armcosim import cli
from armcosim.papers.fotouhi1999 import figures

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.integration


def test_case3_figures_name_the_case3_paper_figures(fmu_dir, tmp_path, drawn_figures, capsys):
    out = tmp_path / "case3"
    assert cli.main(["run", str(ROOT / "scenarios" / "fotouhi_case3.toml"), "--stop", "0.3", "--out", str(out),
                     "--quiet"]) == 0
    seen = drawn_figures(figures)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                   # no matplotlib warning (empty legend ...)
        assert cli.main(["plot", str(out)]) == 0
    names = sorted(p.name for p in (out / "plots").glob("*.png"))
    assert names == sorted(seen) and "estimates.png" in names and "gamma.png" in names
    assert not any(n.startswith("fig") for n in names)
    assert seen["estimates.png"]["axes"][0][0] == "parameter estimates (Fotouhi 1999 fig. 12) - fotouhi_case3 (stop=0.3)"
    assert seen["gamma.png"]["axes"][0][0] == "adaptation gain Gamma(t) (Fotouhi 1999 fig. 13) - fotouhi_case3 (stop=0.3)"
    assert "fig." not in seen["torques.png"]["axes"][0][0]       # the paper shows no torques for case 3
    for name, fig in seen.items():
        for title, xlabel, ylabel in fig["axes"]:
            assert xlabel.endswith("]") and ylabel.endswith("]"), (name, xlabel, ylabel)
            assert "[-]" not in ylabel, (name, ylabel)               # every quantity here has a unit
    # Gamma's unit: the controller's gamma[k] as its modelDescription declares it
    import json
    units = json.loads((out / "run.json").read_text())["units"]
    assert seen["gamma.png"]["axes"][0][2] == f"Gamma [{units['controller.gamma[1]']}]"


def test_only_figures_whose_columns_were_recorded(fmu_dir, tmp_path, drawn_figures):
    text = (ROOT / "scenarios" / "fotouhi_case1.toml").read_text()
    text = text.replace("[metadata]", '[output]\nvariables = ["controller.p_hat", "controller.tau", "plant.phi", '
                                      '"trajectory.phi_d", "plant.tip_y"]\n\n[metadata]')
    sc = tmp_path / "case1_few.toml"
    sc.write_text(text)
    out = tmp_path / "few"
    assert cli.main(["run", str(sc), "--stop", "0.2", "--out", str(out), "--quiet"]) == 0
    seen = drawn_figures(figures)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cli.main(["plot", str(out)]) == 0
    assert sorted(seen) == ["angles.png", "estimates.png", "torques.png"]
    assert seen["estimates.png"]["axes"][0][0] == "parameter estimates (Fotouhi 1999 fig. 3) - case1_few (stop=0.2)"


def test_plot_several_runs_with_chosen_variables(fmu_dir, tmp_path, capsys):
    case1 = str(ROOT / "scenarios" / "fotouhi_case1.toml")
    for name, extra in (("a", []), ("b", ["--set", "controller.alpha=0.8"])):
        assert cli.main(["run", case1, "--stop", "0.2", "--out", str(tmp_path / name), "--quiet", *extra]) == 0
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cli.main(["plot", str(tmp_path / "a"), str(tmp_path / "b"), "--vars", "controller.p_hat[2];plant.phi",
                         "--out", str(tmp_path / "ov")]) == 0
    printed = capsys.readouterr().out.split()
    assert [Path(p).name for p in printed] == ["controller.p_hat[2].png", "plant.phi.png"]
    assert all(Path(p).stat().st_size > 10_000 for p in printed)
    assert cli.main(["plot", str(tmp_path / "a"), "--vars", "plant.nothing", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "armcosim plot: error: 'plant.nothing' is not recorded in any of the runs" in err
    assert "Traceback" not in err
