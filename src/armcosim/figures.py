"""Figure helpers shared by the generic plots and the papers' figure sets (no paper named here).

A figure set is a :class:`FigureSet`: a detector of the columns it applies to and a maker
that writes PNGs; the papers offer theirs through :mod:`armcosim.papers`, and
:func:`armcosim.plotting.plot_run` applies every set whose detector accepts the run.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from .outputs import save_png
from .safeio import safe_filename

__all__ = ["FigureSet", "find_column", "generic_figures", "plot_lines", "pyplot", "save_figure"]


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


def generic_figures(data, columns, out: Path, title: str) -> list[Path]:
    """One figure per component with its recorded variables (at most 12 each).

    Parameters
    ----------
    data : numpy.ndarray
        Structured array of ``results.csv``.
    columns : list of str
        ``data.dtype.names``.
    out : pathlib.Path
        Existing folder for the PNGs.
    title : str
        Prefix of every title.

    Returns
    -------
    list of pathlib.Path
    """
    plt = pyplot()
    t = data["time"]
    made = []
    groups: dict[str, list[str]] = {}
    for c in columns:
        if c != "time":
            groups.setdefault(c.split(".", 1)[0], []).append(c)
    for comp, cols in groups.items():
        fig, ax = plt.subplots(figsize=(7, 4))
        for c in cols[:12]:
            ax.plot(t, data[c], label=c.split(".", 1)[1], lw=1)
        ax.set(xlabel="time (s)", title=f"{title}: {comp}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        made.append(save_figure(fig, out, f"{comp}.png"))
    return made
