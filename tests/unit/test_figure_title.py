"""The one title style (``overlay.figure_title``): a long title (a run with overrides, a
partial run) stays inside the figure instead of running past both edges.

Oracle: matplotlib's own rendered extent of the title on the smallest figure armcosim draws
(7 x 4 inches, after ``tight_layout`` as ``figures.save_figure`` does), against the figure's
width in pixels.
"""
from __future__ import annotations

import pytest

from armcosim.figures import figure_title

pytestmark = pytest.mark.unit

# the title `armcosim plot` gave an interrupted case-3 run with a step override (seen cut at both edges)
SUBJECT = "parameter estimates (Fotouhi 1999 fig. 12)"
CONTEXT = "fotouhi_case3 (step=0.0005) (partial: interrupted, to t = 4.5025 s)"


def test_short_titles_keep_one_line():
    assert figure_title("plant.phi", "c3: fotouhi_case3") == "plant.phi - c3: fotouhi_case3"
    assert figure_title("plant.phi") == "plant.phi"


def test_a_long_title_is_drawn_inside_the_figure():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    title = figure_title(SUBJECT, CONTEXT)
    fig, ax = plt.subplots(figsize=(7, 4))
    try:
        ax.plot([0, 1], [0, 1])
        ax.set(title=title, xlabel="time [s]", ylabel="estimate [kg]")
        fig.tight_layout()
        fig.canvas.draw()
        box = ax.title.get_window_extent()
        assert box.x0 >= 0 and box.x1 <= fig.bbox.width, (box, fig.bbox.width)
        assert box.y1 <= fig.bbox.height, (box, fig.bbox.height)
    finally:
        plt.close(fig)
    assert title.splitlines()[0] == SUBJECT                  # what the figure shows comes first
    assert " ".join(title.split()) == f"{SUBJECT} {CONTEXT}"   # nothing lost but the " - " joint
