"""Figures of any recorded variables, of one run or several overlaid.

``armcosim plot RUN [RUN ...] --vars 'a,b;c'`` and :func:`armcosim.api.overlay`: one figure
per *group* of signals (``;`` separates groups, ``,`` the signals of a group): the signals of
a group share an axes per unit (two units: two axes stacked, one time axis). A signal is a
column (``plant.phi[1]``), a vector's base name (``controller.p_hat``: its elements, those
identically 0 in every run left out with a note) or a slot range (``controller.p_hat[1:2]``:
elements 1 to 2, both included, as the FMU numbers them; ``[3:]``, ``[:2]``). Colour tells the
signals apart, the line style (solid and thick, then dashed, dotted ...) the runs, so two
identical runs stay visible; legends sit beside the axes, never over the data. ``tmin`` /
``tmax`` cut the time window; ``baseline`` draws each run minus the baseline run (equal time
grids only: interpolating would hide a grid difference, :func:`armcosim.results.compare`).
The times of applied events are dotted vertical lines, a partial run is marked (legend, ``x``
at its last row), units label every axis, seconds the time axis.
One title style for every figure armcosim draws: :func:`figure_title` (defined in
:mod:`armcosim.figures` with :func:`axis_label`, the figure helpers).
"""
from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

from .figures import TITLE_WIDTH, axis_label, figure_title

__all__ = ["RUN_STYLES", "TITLE_WIDTH", "axis_label", "default_names", "figure_title", "file_stem", "parse_groups",
           "plot_variables", "select_columns"]

#: Line style and width of run 1, 2, ... of an overlay: a thick solid line under thinner dashed
#: and dotted ones, so that identical runs do not hide each other.
RUN_STYLES = (("-", 2.6), ((0, (5, 2)), 1.6), ((0, (1, 1.5)), 1.8), ((0, (6, 2, 1, 2)), 1.3),
              ((0, (2, 3)), 1.1), ((0, (8, 2, 1, 2, 1, 2)), 1.1))

_SLOTS = re.compile(r"^(?P<base>.+)\[(?P<lo>\d*):(?P<hi>\d*)\]$")


def file_stem(name: str) -> str:
    """A plain file name for a variable name: ``controller.p_hat[1]`` stays as it is, ``a/b`` -> ``a_b``
    (:func:`armcosim.safeio.safe_filename`: never a path, no leading dot)."""
    from .safeio import safe_filename
    return safe_filename(name)


def parse_groups(text: str) -> list[list[str]]:
    """``"a,b;c"`` -> ``[["a", "b"], ["c"]]``: groups separated by ``;``, signals by ``,`` (blanks dropped).

    A comma inside brackets is part of the name: ``"a.m[1,2],b"`` -> ``[["a.m[1,2]", "b"]]`` (an FMI 3.0
    matrix element)."""
    import re

    groups = [[n.strip() for n in re.split(r",(?![^\[\]]*\])", g) if n.strip()] for g in (text or "").split(";")]
    return [g for g in groups if g]


def _bare(name: str) -> str:
    """``base[1:2]`` -> ``base`` (for suggestions)."""
    m = _SLOTS.match(name)
    return m["base"] if m else name


def select_columns(result, name: str) -> list[str]:
    """The columns of ``result`` that the signal ``name`` draws: itself, a vector's elements, or
    the elements ``lo..hi`` (both included) of ``base[lo:hi]``; ``[]`` if it recorded none."""
    from .results import vector_columns

    cols = result.columns
    if name in cols:
        return [name]
    m = _SLOTS.match(name)
    if m:
        lo = int(m["lo"]) if m["lo"] else 1
        hi = int(m["hi"]) if m["hi"] else 1 << 30
        return [c for c in vector_columns(cols, m["base"]) if lo <= int(c[len(m["base"]) + 1:-1]) <= hi]
    return vector_columns(cols, name)


def as_result(r):
    """``(result, folder or None)``."""
    if isinstance(r, (str, os.PathLike)):
        from .results import load
        return load(r), Path(r)
    return r, None


def run_label(res, folder, names_seen: dict[str, int]) -> str:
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


def time_window(r, tmin, tmax):
    """Row mask of ``r`` inside [tmin, tmax]."""
    import numpy as np

    t = r.time
    keep = np.ones(len(t), dtype=bool)
    if tmin is not None:
        keep &= t >= tmin
    if tmax is not None:
        keep &= t <= tmax
    return keep


def _resolve_groups(res, groups, notes):
    """Per group: its signals as ``(name, [per run: columns])``; identically-zero elements of a
    vector named by its base name left out (a note); ``KeyError`` for names no run recorded."""
    import numpy as np

    from .results import suggest_column, vector_columns

    missing = [n for g in groups for n in g if not any(select_columns(r, n) for r in res)]
    if missing:
        cols = res[0].columns
        raise KeyError("; ".join(f"{n!r} is not recorded in any of the runs{suggest_column(_bare(n), cols)}"
                                 for n in missing))
    out = []
    for g in groups:
        signals = []
        for n in g:
            per_run = [select_columns(r, n) for r in res]
            is_base = not any(n in r.columns for r in res) and not _SLOTS.match(n) and any(
                vector_columns(r.columns, n) for r in res)
            if is_base:
                zero = {c for c in {c for cs in per_run for c in cs}
                        if all(c not in r.columns or not np.any(r.data[c]) for r in res)}
                if zero and len(zero) < len({c for cs in per_run for c in cs}):
                    if notes is not None:
                        idx = sorted(int(c[len(n) + 1:-1]) for c in zero)
                        notes.append(f"{n}: element(s) {', '.join(map(str, idx))} are 0 throughout in every run: "
                                     f"left off (name one, {n}[{idx[0]}], or a range, {n}[{idx[0]}:{idx[-1]}], to draw it)")
                    per_run = [[c for c in cs if c not in zero] for cs in per_run]
            signals.append((n, per_run))
        out.append(signals)
    return out


def _group_stem(group: Sequence[str]) -> str:
    return file_stem("+".join(group))


def plot_variables(results: Sequence, names: Sequence, *, out: str | os.PathLike | None = None,
                   title: str | None = None, events: bool = True, overwrite: bool = False,
                   notes: list[str] | None = None, tmin: float | None = None, tmax: float | None = None,
                   baseline=None):
    """Draw groups of signals for every result (``SimulationResult`` or run folder).

    Parameters
    ----------
    results : sequence
        ``SimulationResult`` objects or run folders, overlaid (one line style each, :data:`RUN_STYLES`).
    names : sequence of str or of sequences of str
        One figure per entry: a name alone, or a group of names drawn together (see the module
        docstring for what a name may be); empty: :func:`default_names`, each alone.
    out : path-like, optional
        Write the PNGs there (``a+b.png`` for a group ``a, b``) and return their paths; PNGs
        already there are kept unless ``overwrite`` (:func:`armcosim.outputs.prepare_output_dir`).
    title : str, optional
        The context of the titles (default: the run's label, or "N runs").
    events : bool
        Mark the times of applied events.
    overwrite : bool
        Replace PNGs already in ``out``.
    notes : list of str, optional
        Receives a line for each run left off a figure, for elements left out, for differences.
    tmin, tmax : float, optional
        The time window drawn (s).
    baseline : SimulationResult or path-like, optional
        Draw each result minus this run (same time grid; a different one is a ``ValueError``
        naming both).

    Returns
    -------
    list
        The matplotlib figures, or with ``out`` the PNG paths written.

    Raises
    ------
    KeyError
        A name no run recorded (with a close match).
    ValueError
        No results, an empty window, or a baseline on another time grid.
    """
    import numpy as np

    from .figures import pyplot

    pairs = [as_result(r) for r in results]
    res = [r for r, _ in pairs]
    if not res:
        raise ValueError("plot_variables: no results given")
    for r in res:
        if len(r.data) == 0:
            from .outputs import OutputError
            raise OutputError(r.label, f"the run recorded no rows (status {r.status}); nothing to plot")
    groups = [[n] if isinstance(n, str) else list(n) for n in (list(names) or default_names(res))]
    base = None
    if baseline is not None:
        base, base_dir = as_result(baseline)
        base_label = run_label(base, base_dir, {})
        for r, folder in pairs:
            if len(r.data) != len(base.data) or not np.array_equal(r.time, base.time):
                raise ValueError(f"--diff: {folder or r.label} and the baseline {base_dir or base.label} have different "
                                 f"time grids ({len(r.data)} and {len(base.data)} rows); a difference needs equal "
                                 "grids (interpolating would hide a grid difference)")
    resolved = _resolve_groups(res, groups, notes)
    seen: dict[str, int] = {}
    labels = [run_label(r, folder, seen) for r, folder in pairs]
    context = title or (labels[0] if len(res) == 1 else f"{len(res)} runs")
    if base is not None:
        context = f"{context} minus {base_label}"
    masks = [time_window(r, tmin, tmax) for r in res]
    if not any(m.any() for m in masks):
        raise ValueError(f"the time window {tmin if tmin is not None else '-inf'} .. {tmax if tmax is not None else 'inf'} s "
                         f"holds no recorded row of any run")
    plt = pyplot()
    figs = []
    for group, signals in zip(groups, resolved):
        fig = _group_figure(plt, res, labels, group, signals, masks, base, events, context, notes)
        figs.append((group, fig))
    if out is None:
        return [f for _, f in figs]
    from .outputs import prepare_output_dir, save_png

    out = Path(out)
    stems = [_group_stem(g) for g, _ in figs]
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


def _group_figure(plt, res, labels, group, signals, masks, base, events, context, notes):
    """One figure: an axes per unit among the group's signals, each signal a colour, each run a line style."""
    import numpy as np

    by_unit: dict[str, list] = {}
    for name, per_run in signals:          # a vector whose elements differ in unit (p_hat: kg, kg.m2) is split
        unit_of = {c: r.units.get(c, "") for r, cs in zip(res, per_run) for c in cs}
        for unit in dict.fromkeys(unit_of.values()):
            by_unit.setdefault(unit, []).append((name, [[c for c in cs if unit_of[c] == unit] for cs in per_run]))
    fig, axes = plt.subplots(len(by_unit), 1, figsize=(9.0, 1.4 + 3.0 * len(by_unit)), sharex=True, squeeze=False,
                             layout="constrained")
    colour = 0
    for ax, (unit, sigs) in zip(axes[:, 0], by_unit.items()):
        for name, per_run in sigs:
            ncols = max(len(cs) for cs in per_run)
            for j in range(ncols):
                for i, (r, lab, cs, keep) in enumerate(zip(res, labels, per_run, masks)):
                    if j >= len(cs):
                        if j == 0 and notes is not None:
                            notes.append(f"{lab}: has no {name!r}; left off its figure")
                        continue
                    c = cs[j]
                    y = r.data[c].astype(float)
                    if base is not None:
                        if c not in base.columns:
                            if notes is not None:
                                notes.append(f"the baseline has no {c!r}; its difference is not drawn")
                            continue
                        y = y - base.data[c]
                        if notes is not None and keep.any():
                            d = np.abs(y[keep])
                            k = int(np.argmax(d))
                            notes.append(f"{lab}: max |{c} - baseline| = {d[k]:.6g} {unit}".rstrip()
                                         + f" at t = {r.time[keep][k]:.6g} s")
                    ls, lw = RUN_STYLES[i % len(RUN_STYLES)] if len(res) > 1 else ("-", 1.4)
                    what = c if len(signals) > 1 or ncols > 1 else ""
                    line_label = " ".join(x for x in ((lab if len(res) > 1 else ""), what) if x) or c
                    ax.plot(r.time[keep], y[keep], color=f"C{(colour + j) % 10}", ls=ls, lw=lw, label=line_label)
                    if r.partial and keep[-1]:
                        ax.plot(r.time[-1:], y[-1:], "x", color=f"C{(colour + j) % 10}", ms=8)
            colour += ncols
        if events:
            for i, (r, keep) in enumerate(zip(res, masks)):
                for ev in r.metadata.get("events_applied") or ():
                    t = float(ev["time"])
                    if keep.any() and r.time[keep][0] <= t <= r.time[keep][-1]:
                        ax.axvline(t, color="0.4", ls=":", lw=1)
        bases = {_bare(n).split(".", 1)[-1] for n, _ in sigs}
        quantity = bases.pop() if len(bases) == 1 else "value"
        if base is not None:
            quantity = f"{quantity} - baseline"
        ax.set_ylabel(axis_label(quantity, unit))
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)
    axes[-1, 0].set_xlabel(axis_label("time", "s"))
    axes[0, 0].set_title(figure_title(", ".join(group), context))
    return fig
