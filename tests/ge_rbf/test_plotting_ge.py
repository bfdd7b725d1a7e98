"""Figures 7-12 of the RBF controller from a results table (synthetic columns, no run)."""
from __future__ import annotations

import numpy as np
import pytest

from armcosim.papers.ge2000 import figures as plotting_ge

pytestmark = pytest.mark.unit

COLS = ["plant.x", "trajectory.x_d", "trajectory.xco_d", "plant.tip_xo", "plant.lambda",
        "trajectory.lambda_d", "controller.tau[1]", "controller.tau[2]", "controller.f2",
        "controller.e[1]", "controller.e[2]", "controller.robust[1]", "controller.robust[2]",
        *(f"controller.{X}_{k}" for X in "MCG" for k in ("hat_norm", "norm", "err_norm"))]


def _table(n=50):
    t = np.linspace(0.0, 1.0, n)
    data = np.zeros(n, dtype=[("time", float)] + [(c, float) for c in COLS])
    data["time"] = t
    for i, c in enumerate(COLS):
        data[c] = 1.0 + 0.1 * np.sin(3 * t + i)
    return data


def test_detects_only_rbf_runs():
    assert plotting_ge.is_ge_rbf(["time", *COLS])
    assert not plotting_ge.is_ge_rbf(["time", *[c for c in COLS if "hat_norm" not in c]])


def test_writes_figures_7_to_12(tmp_path, monkeypatch):
    # every column of the table is drawn, against time, with its own values (each column
    # is a distinct sinusoid, so a curve drawn from the wrong column does not match)
    data = _table()
    from matplotlib.figure import Figure
    drawn = []
    savefig = Figure.savefig

    def keep(fig, fname, *args, **kwargs):          # the curves of every figure written
        for ax in fig.axes:
            for line in ax.get_lines():
                drawn.append((str(fname), np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)))
        return savefig(fig, fname, *args, **kwargs)
    monkeypatch.setattr(Figure, "savefig", keep)
    made = plotting_ge.ge_rbf_figures(data, list(data.dtype.names), tmp_path, "run")
    names = sorted(p.name for p in made)
    for no in ("07", "08", "09", "10", "11", "12"):
        assert any(f"fig{no}" in n for n in names), no
    assert all(p.is_file() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in made)
    curves = [(x, y) for _, x, y in drawn if len(y) == len(data)]
    for c in COLS:
        want = data[c]
        if c.endswith("_err_norm"):             # drawn relative to the true norm, floored at 1e-6
            want = np.maximum(want / data[c.replace("_err_norm", "_norm")], 1e-6)
        assert any(np.array_equal(x, data["time"]) and np.array_equal(y, want) for x, y in curves), c


def test_offered_to_plotting_through_the_paper():
    from armcosim.papers import figure_sets
    from armcosim.papers.ge2000 import PAPER
    names = [fs.name for fs in figure_sets()]
    assert names.count(plotting_ge.NAME) == 1
    rbf = next(fs for fs in PAPER.figures if fs.name == plotting_ge.NAME)
    assert rbf.detect is plotting_ge.is_ge_rbf and rbf.make is plotting_ge.ge_rbf_figures


@pytest.mark.parametrize("make", [plotting_ge.ge_figures, plotting_ge.ge_rbf_figures])
def test_one_title_style_and_units_on_every_axis(make, tmp_path, drawn_figures):
    # the style of every armcosim figure (armcosim.figures.figure_title / axis_label): "subject - run",
    # "quantity [unit]", time in seconds on the bottom axes
    seen = drawn_figures(plotting_ge)
    data = _table()
    make(data, list(data.dtype.names), tmp_path, "ge_run (stop=1)")
    assert seen
    for name, drawn in seen.items():
        axes = drawn["axes"]
        assert axes[0][0].endswith(" - ge_run (stop=1)"), (name, axes[0][0])
        assert axes[-1][1] == "time [s]", name
        for _, _, ylabel in axes:
            assert ylabel.endswith("]") and "[" in ylabel, (name, ylabel)
        if "fig" in name:                                        # the paper's figure number in the title
            assert "(Ge 2000 fig. " in axes[0][0], (name, axes[0][0])
