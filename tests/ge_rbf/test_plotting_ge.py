"""Figures 7-12 of the RBF controller from a results table (synthetic columns, no run)."""
from __future__ import annotations

import numpy as np
import pytest

from armcosim import plotting_ge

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


def test_writes_figures_7_to_12(tmp_path):
    data = _table()
    made = plotting_ge.ge_rbf_figures(data, list(data.dtype.names), tmp_path, "run")
    names = sorted(p.name for p in made)
    for no in ("07", "08", "09", "10", "11", "12"):
        assert any(f"fig{no}" in n for n in names), no
    assert all(p.is_file() and p.stat().st_size > 1000 for p in made)


def test_register_once():
    sets = []
    plotting_ge.register(sets)
    plotting_ge.register(sets)
    assert [s[0] for s in sets] == [plotting_ge.NAME]
    assert sets[0][1] is plotting_ge.is_ge_rbf
