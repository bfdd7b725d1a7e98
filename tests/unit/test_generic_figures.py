"""``armcosim plot`` of a run no paper recognises (generic figures, one per component):
units on every y axis from the run's ``units`` (``run.json``), time in seconds, the one
title style, String columns left out instead of drawn.

Oracle: the units written into the hand-made ``run.json`` below, read back off the saved
figures' axes.
"""
from __future__ import annotations

import json

import pytest

from armcosim import figures
from armcosim.plotting import plot_run

pytestmark = pytest.mark.unit


def test_generic_figures_label_every_axis_with_its_unit(tmp_path, drawn_figures):
    d = tmp_path / "run"
    d.mkdir()
    (d / "results.csv").write_text('"time","arm.x[1]","arm.x[2]","arm.v","arm.n","tag.s"\n'
                                   '0,1,2,0.5,3,"a"\n0.5,2,3,0.25,3,"b"\n1,3,4,0,4,"c"\n')
    (d / "run.json").write_text(json.dumps({
        "status": "ok", "partial": False, "columns": ["time", "arm.x[1]", "arm.x[2]", "arm.v", "arm.n", "tag.s"],
        "units": {"arm.x[1]": "m", "arm.x[2]": "m", "arm.v": "m/s", "arm.n": ""}}))
    seen = drawn_figures(figures)
    made = plot_run(d)
    assert [p.name for p in made] == ["arm.png"]              # the String-only component draws nothing
    axes = seen["arm.png"]["axes"]
    assert [y for _, _, y in axes] == ["x [m]", "v [m/s]", "n [-]"]
    assert axes[-1][1] == "time [s]"
    assert axes[0][0] == "arm - run"                          # figure_title(subject, the run's label)
