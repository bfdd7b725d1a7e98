"""Figures of any recorded variables, of one run or several overlaid.

``armcosim plot RUN [RUN ...] --vars NAME,...`` and :func:`armcosim.api.overlay`:
one figure per name (a vector's base name draws all its elements), every run on it in
its own colour with a legend naming the run and its overrides, the times of applied
events marked by dotted vertical lines, a partial run marked (legend, ``x`` at its
last row), the unit of the variable on the y axis and seconds on the x axis.
One title style for every figure armcosim draws: :func:`figure_title` (defined in
:mod:`armcosim.figures` with :func:`axis_label`, the figure helpers).
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from .figures import TITLE_WIDTH, axis_label, figure_title

__all__ = ["TITLE_WIDTH", "axis_label", "default_names", "figure_title", "file_stem", "plot_variables"]


def file_stem(name: str) -> str:
    """A plain file name for a variable name: ``controller.p_hat[1]`` stays as it is, ``a/b`` -> ``a_b``
    (:func:`armcosim.safeio.safe_filename`: never a path, no leading dot)."""
    from .safeio import safe_filename
    return safe_filename(name)


def _as_result(r):
    """``(result, folder or None)``."""
    if isinstance(r, (str, os.PathLike)):
        from .results import load
        return load(r), Path(r)
    return r, None


def _label(res, folder, names_seen: dict[str, int]) -> str:
    base = res.label
    if folder is not None and folder.name != base.split(" (", 1)[0]:
        base = f"{folder.name}: {base}"
    n = names_seen.get(base, 0)
    names_seen[base] = n + 1
    label = base if n == 0 else f"{base} #{n + 1}"
    if res.partial:
        t = f", to t = {res.time[-1]:.6g} s" if len(res.data) else ""
        label += f" [partial: {'never finished' if res.never_finished else res.status}{t}]"
    return label


def default_names(results) -> list[str]:
    """The names plotted when none are given: the scenario's ``summary`` (``[metadata]``)
    if set, else every recorded variable of the first run by base name."""
    first = results[0]
    summary = (first.metadata.get("metadata") or {}).get("summary")
    if summary:
        return [str(s) for s in summary]
    out: list[str] = []
    for c in first.columns[1:]:
        b = c.split("[", 1)[0]
        if b not in out:
            out.append(b)
    return out


def plot_variables(results: Sequence, names: Sequence[str], *, out: str | os.PathLike | None = None,
                   title: str | None = None, events: bool = True, overwrite: bool = False,
                   notes: list[str] | None = None):
    """Draw ``names`` for every result (``SimulationResult`` or run folder).

    Returns the matplotlib figures, or with ``out`` the PNG paths written there (the
    folder follows :func:`armcosim.outputs.prepare_output_dir`: PNGs already there are kept
    unless ``overwrite``).  A name no run recorded is a ``KeyError`` naming it (with a
    close match); a run lacking a name others have is left off that figure (a note).
    """
    from .figures import pyplot
    from .results import vector_columns

    pairs = [_as_result(r) for r in results]
    res = [r for r, _ in pairs]
    if not res:
        raise ValueError("plot_variables: no results given")
    for r in res:
        if len(r.data) == 0:
            from .outputs import OutputError
            raise OutputError(r.label,
                              f"the run recorded no rows (status {r.status}); nothing to plot")
    names = list(names) or default_names(res)
    missing = [n for n in names if not any(n in r for r in res)]
    if missing:
        from .results import suggest_column
        cols = res[0].columns
        raise KeyError("; ".join(f"{n!r} is not recorded in any of the runs{suggest_column(n, cols)}"
                                 for n in missing))
    seen: dict[str, int] = {}
    labels = [_label(r, folder, seen) for r, folder in pairs]
    context = title or (labels[0] if len(res) == 1 else f"{len(res)} runs")
    plt = pyplot()
    figs = []
    for name in names:
        fig, ax = plt.subplots(figsize=(7.5, 4.2))
        unit = None
        for i, (r, lab) in enumerate(zip(res, labels)):
            if name not in r:
                if notes is not None:
                    notes.append(f"{lab}: has no {name!r}; left off its figure")
                continue
            cols = [name] if name in r.columns else vector_columns(r.columns, name)
            unit = unit if unit is not None else r.unit(name)
            colour = f"C{i % 10}"
            styles = ["-", "--", ":", "-."]
            for j, c in enumerate(cols):
                elem = c[len(name):] if len(cols) > 1 else ""
                line_label = f"{lab}{' ' + elem if elem else ''}" if len(res) > 1 else (c.split(".", 1)[1])
                ax.plot(r.time, r.data[c], color=colour if len(res) > 1 else None,
                        ls=styles[j % len(styles)] if len(res) > 1 else "-", lw=1.2, label=line_label)
                if r.partial:
                    ax.plot(r.time[-1:], r.data[c][-1:], "x", color=colour if len(res) > 1 else "k", ms=8)
            if events:
                for ev in r.metadata.get("events_applied") or ():
                    ax.axvline(float(ev["time"]), color=colour if len(res) > 1 else "0.4", ls=":", lw=1)
        quantity = name.split(".", 1)[1] if "." in name else name
        ax.set(xlabel=axis_label("time", "s"), ylabel=axis_label(quantity, unit),
               title=figure_title(name, context))
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=7)
        fig.tight_layout()
        figs.append((name, fig))
    if out is None:
        return [f for _, f in figs]
    from .outputs import prepare_output_dir, save_png

    out = Path(out)
    stems = [file_stem(n) for n, _ in figs]
    existing = sorted(p.name for p in out.glob("*.png")) if out.is_dir() else []
    lock = prepare_output_dir(out, existing=[s + ".png" for s in stems if s + ".png" in existing],
                              overwrite=overwrite, what="plots folder")
    paths = []
    try:
        for stem, (_, fig) in zip(stems, figs):
            paths.append(save_png(fig, out / f"{stem}.png"))
            plt.close(fig)
    finally:
        lock.release()
    return paths
