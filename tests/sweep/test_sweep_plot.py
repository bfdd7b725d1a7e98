"""``armcosim plot SWEEP_DIR`` / ``api.plot_sweep``: each metric against each axis (a line per value of the
other axis), a heat map over the two axes, failed runs marked, units on the axes (issue 28)."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from armcosim import cli

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "fotouhi_case1.toml"

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def sweep_dir(fmu_dir, tmp_path_factory):
    """3 x 2 runs of case 1 to 0.2 s; kp = 1e8 makes the plant's step fail (math domain error): 2 failed runs."""
    out = tmp_path_factory.mktemp("gsweep") / "gsweep"
    assert cli.main(["sweep", str(CASE1), "--stop", "0.2", "--out", str(out), "--workers", "0",
                     "--vary", "controller.kp[1],controller.kp[2]=[100,400,1e8]",
                     "--vary", "plant.m_b=[1.5,2.5]"]) == 1          # 1: some runs failed
    return out


def _table(path):
    with open(path, newline="") as f:            # read here with csv, not with armcosim's reader
        return list(csv.DictReader(f))


def _unit(fmu, name):
    from fmpy import read_model_description
    return next(v.unit or v.declaredType.unit for v in read_model_description(str(fmu)).modelVariables
                if v.name == name)


def test_sweep_folder_plots_metrics_against_axes_with_failed_runs_marked(sweep_dir, fmu_dir, tmp_path, monkeypatch,
                                                                          capsys):
    from armcosim import outputs
    kept = {}
    save = outputs.save_png

    def keep(fig, path):
        kept[Path(path).name] = fig
        return save(fig, path)
    monkeypatch.setattr(outputs, "save_png", keep)
    rows = _table(sweep_dir / "sweep.csv")
    failed = [r for r in rows if r["status"] != "ok"]
    assert len(rows) == 6 and len(failed) == 2 and all(r["controller.kp[1]"] == "100000000.0" or
                                                        float(r["controller.kp[1]"]) == 1e8 for r in failed)
    capsys.readouterr()
    assert cli.main(["plot", str(sweep_dir)]) == 0
    out, err = capsys.readouterr()
    written = [Path(p) for p in out.split()]
    assert all(p.parent == sweep_dir / "plots" and p.stat().st_size > 10_000 for p in written)
    assert "final:controller.p_hat[2].png".replace(":", "_") in {p.name for p in written}
    assert err.count("failed: plant: fmi2DoStep") == 2            # each failed run named, with its message
    fig = kept["final_controller.p_hat[2].png"]
    line_vs_kp, line_vs_mb, heat = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"][:3]
    # units: the FMUs' own declarations (read with fmpy here)
    kp_unit = _unit(fmu_dir / "AdaptiveComputedTorque.fmu", "kp[1]")
    kg = _unit(fmu_dir / "AdaptiveComputedTorque.fmu", "p_hat[2]")
    mb = _unit(fmu_dir / "TwoLinkArm.fmu", "m_b")
    assert line_vs_kp.get_xlabel() == f"controller.kp[1] = controller.kp[2] [{kp_unit}]"
    assert line_vs_kp.get_ylabel() == f"final:controller.p_hat[2] [{kg}]"
    assert line_vs_mb.get_xlabel() == f"plant.m_b [{mb}]" and heat.get_ylabel() == f"plant.m_b [{mb}]"
    assert line_vs_kp.get_xscale() == "log"                        # 100 .. 1e8
    # a line per value of the other axis, through the table's values
    ok = [r for r in rows if r["status"] == "ok"]
    for m_b in ("1.5", "2.5"):
        want = sorted((float(r["controller.kp[1]"]), float(r["final:controller.p_hat[2]"])) for r in ok
                      if r["plant.m_b"] == m_b)
        line = next(ln for ln in line_vs_kp.get_lines() if ln.get_label() == f"plant.m_b = {m_b}")
        assert list(zip(line.get_xdata(), line.get_ydata())) == want
    # failed runs: red crosses (no value: on the bottom edge), in both line panels
    for ax in (line_vs_kp, line_vs_mb):
        crosses = [ln for ln in ax.get_lines() if ln.get_label().startswith("failed run")]
        assert len(crosses) == 1 and len(crosses[0].get_xdata()) == 2 and crosses[0].get_color() == "red"
    # the heat map: the table's values cell by cell, the failed cells hatched, not coloured
    mesh = heat.collections[0]
    z = np.ma.filled(mesh.get_array(), np.nan).reshape(2, 3)      # rows m_b 1.5, 2.5; columns kp 100, 400, 1e8
    for r in rows:
        i = ("1.5", "2.5").index(r["plant.m_b"])
        j = [100.0, 400.0, 1e8].index(float(r["controller.kp[1]"]))
        if r["status"] == "ok":
            assert z[i, j] == float(r["final:controller.p_hat[2]"])
        else:
            assert math.isnan(z[i, j])
    assert sum(1 for p in heat.patches if p.get_hatch() == "xx") == 2
    # a settling time is in seconds (the paper's word), a count has unit 1
    if "settle5_controller.p_hat[1].png" in kept:
        ax = kept["settle5_controller.p_hat[1].png"].axes[0]
        assert ax.get_ylabel().endswith("[s]")
    assert kept["resets.png"].axes[0].get_ylabel() == "resets [1]"


def test_sweep_folder_hints_and_refusals(sweep_dir, tmp_path, capsys):
    from armcosim import api
    from armcosim.errors import ArmCosimError
    from armcosim.results import load

    with pytest.raises(ArmCosimError, match="is a sweep folder"):         # was: not a run folder (no run.json)
        load(sweep_dir)
    paths = api.plot_sweep(sweep_dir, out=tmp_path / "p", metrics=["max_tip_error_m"])
    assert [p.name for p in paths] == ["max_tip_error_m.png"]
    capsys.readouterr()
    assert cli.main(["plot", str(sweep_dir), "--metrics", "nope", "--out", str(tmp_path / "q")]) == 2
    err = capsys.readouterr().err
    assert "'nope': not a metric column" in err and "max_tip_error_m" in err and "Traceback" not in err
    assert cli.main(["plot", str(sweep_dir), "--vars", "plant.phi", "--out", str(tmp_path / "q")]) == 2
    assert "is a sweep folder" in capsys.readouterr().err
