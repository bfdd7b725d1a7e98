"""Figure helpers shared by the generic plots and the papers' figure sets (no paper named here).

A figure set is a :class:`FigureSet`: a detector of the columns it applies to and a maker
that writes PNGs; the papers offer theirs through :mod:`armcosim.papers`, and
:func:`armcosim.plotting.plot_run` applies every set whose detector accepts the run.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from .outputs import save_png
from .safeio import safe_filename

__all__ = ["TITLE_WIDTH", "FigureSet", "axis_label", "figure_title", "find_column", "generic_figures", "plot_lines",
           "pyplot", "save_figure"]


@dataclass(frozen=True)
class FigureSet:
    """A named set of figures for the runs whose columns ``detect`` accepts.

    Attributes
    ----------
    name : str
        E.g. ``"fotouhi1999"``.
    detect : callable
        ``detect(columns) -> bool``.
    make : callable
        ``make(data, columns, out_dir, title, run_dir) -> list[Path]``: write the PNGs of the
        run (``data`` the structured array of ``results.csv``, ``run_dir`` its folder, for
        ``run.json``) into ``out_dir``.
    """

    name: str
    detect: Callable[[Sequence[str]], bool]
    make: Callable[..., list[Path]]


#: Characters of a title line that fit over a 7-inch axes at the default font size.
TITLE_WIDTH = 76


def figure_title(subject: str, context: str | None = None) -> str:
    """``"subject - context"``: what the figure shows, then which run(s) (one style everywhere).

    A title longer than :data:`TITLE_WIDTH` characters (a run with several overrides, a
    partial run) is broken into lines, the subject on the first, so it never runs past the
    figure's edges.

    Parameters
    ----------
    subject : str
        What the figure shows (``"plant.phi"``, ``"parameter estimates (Fotouhi 1999 fig. 12)"``).
    context : str, optional
        Which run or runs (``SimulationResult.label``, ``"2 runs"``).
    """
    if not context:
        return subject
    one = f"{subject} - {context}"
    if len(one) <= TITLE_WIDTH:
        return one
    import textwrap
    return "\n".join([*textwrap.wrap(subject, TITLE_WIDTH), *textwrap.wrap(context, TITLE_WIDTH)])


def axis_label(quantity: str, unit: str | None) -> str:
    """``"quantity [unit]"``; ``"quantity [-]"`` for a variable whose FMU declares no unit.

    Parameters
    ----------
    quantity : str
        What the axis shows.
    unit : str or None
        The unit as the FMU declares it (``""`` or ``None``: none).
    """
    return f"{quantity} [{unit or '-'}]"


def find_column(columns, suffix: str) -> str | None:
    """The first column ``instance.<suffix>`` (``None`` if there is none).

    Parameters
    ----------
    columns : sequence of str
        Column names (``instance.variable``).
    suffix : str
        The variable name, e.g. ``"p_hat[1]"``.
    """
    hits = [c for c in columns if c.endswith("." + suffix)]
    return hits[0] if hits else None


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, out_dir: Path, name: str) -> Path:
    """Write ``fig`` as ``out_dir/name`` (:func:`armcosim.outputs.save_png`), close it, return the path.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    out_dir : path-like
        Existing folder.
    name : str
        File name (made a plain, safe name ending in ``.png``).
    """
    # the name may come from a column name (``_generic``): one plain file name, in out_dir
    path = Path(out_dir) / safe_filename(name.removesuffix(".png"), suffix=".png")
    fig.tight_layout()
    save_png(fig, path)
    pyplot().close(fig)
    return path


def plot_lines(ax, t, data, cols, labels, styles=None):
    """Plot the columns ``cols`` (``None`` entries skipped) against ``t`` with a grid and legend.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    t : numpy.ndarray
        Time (s).
    data : numpy.ndarray
        Structured array with the columns.
    cols : sequence of str or None
        Column names; ``None`` entries are skipped.
    labels : sequence of str
        One legend label per column.
    styles : sequence of str, optional
        Matplotlib line styles, one per column (default solid).
    """
    for i, (c, lab) in enumerate(zip(cols, labels)):
        if c is not None:
            ax.plot(t, data[c], (styles or ["-"] * len(cols))[i], label=lab, lw=1.2)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def generic_figures(data, columns, out: Path, title: str, units: Mapping[str, str] | None = None) -> list[Path]:
    """One figure per component with its recorded numeric variables (at most 12 each), one
    axes per unit, each y axis labelled with its unit (:func:`axis_label`).

    Parameters
    ----------
    data : numpy.ndarray
        Structured array of ``results.csv``.
    columns : list of str
        ``data.dtype.names``.
    out : pathlib.Path
        Existing folder for the PNGs.
    title : str
        Which run (the context of every title, :func:`figure_title`).
    units : mapping of str to str, optional
        Unit of each column (``SimulationResult.units``); a column without one is ``[-]``.

    Returns
    -------
    list of pathlib.Path
    """
    plt = pyplot()
    t = data["time"]
    units = units or {}
    made = []
    groups: dict[str, list[str]] = {}
    for c in columns:
        if c != "time" and data[c].dtype.kind in "biuf":      # String columns are not drawn
            groups.setdefault(c.split(".", 1)[0], []).append(c)
    for comp, cols in groups.items():
        by_unit: dict[str, list[str]] = {}
        for c in cols[:12]:
            by_unit.setdefault(units.get(c, ""), []).append(c)
        fig, axes = plt.subplots(len(by_unit), 1, figsize=(7, 4 if len(by_unit) == 1 else 1.2 + 2.2 * len(by_unit)),
                                 sharex=True, squeeze=False)
        for ax, (unit, group) in zip(axes[:, 0], by_unit.items()):
            for c in group:
                ax.plot(t, data[c], label=c.split(".", 1)[-1], lw=1)     # a column without a '.' as it is
            bases = {c.split(".", 1)[-1].split("[", 1)[0] for c in group}
            ax.set_ylabel(axis_label(bases.pop() if len(bases) == 1 else "value", unit))
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, ncol=2)
        axes[-1, 0].set_xlabel("time [s]")
        axes[0, 0].set_title(figure_title(comp, title))
        made.append(save_figure(fig, out, f"{comp}.png"))
    return made


def step_size_figure(adaptive: dict, out: Path, title: str) -> Path:
    """``step_size.png``: the accepted macro steps h(t) of an ``algorithm = "adaptive"`` run (``run.json``
    ``adaptive``, at each step's end), the rejected ones marked at their start, and each step's error norm.

    Parameters
    ----------
    adaptive : dict
        ``run.json`` ``adaptive`` (:class:`armcosim.master.adaptive.AdaptiveStats`).
    out : pathlib.Path
        Existing folder for the PNG.
    title : str
        Which run.
    """
    import numpy as np

    plt = pyplot()
    steps = np.asarray(adaptive["steps"]["rows"], dtype=float).reshape(-1, 3)
    rej = np.asarray(adaptive["rejections"]["rows"], dtype=float).reshape(-1, 3)
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 5.4), sharex=True)
    ax.step(steps[:, 0], steps[:, 1], where="pre", lw=1, label=f"accepted ({len(steps)})")
    if len(rej):
        ax.plot(rej[:, 0], rej[:, 1], "x", color="C3", ms=4, label=f"rejected ({len(rej)})")
    ax.set_yscale("log")
    ax.set_ylabel(axis_label("h", "s"))
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax2.semilogy(steps[:, 0], np.maximum(steps[:, 2], 1e-16), lw=0.8)
    ax2.axhline(1.0, color="C3", lw=0.8, ls="--")
    ax2.set_ylabel(f"error norm (rtol {adaptive['rtol']:g}, atol {adaptive['atol']:g})", fontsize=8)
    ax2.set_xlabel("time [s]")
    ax2.grid(True, alpha=0.3, which="both")
    ax.set_title(figure_title("adaptive step size", title))
    return save_figure(fig, out, "step_size.png")

