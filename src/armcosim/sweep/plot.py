"""Figures of a sweep folder (``armcosim plot SWEEP_DIR``, :func:`armcosim.api.plot_sweep`).

One PNG per metric column of ``sweep.csv`` (``<metric>.png``), with one panel per axis of
the design (the metric against that axis, one line per combination of the other axes' values,
marked so that equal lines stay visible) and, for every pair of axes, a heat map of the metric
over the two (one per combination of the remaining axes' values, at most
:data:`MAX_HEATMAPS_PER_PAIR`). Failed runs are red crosses: at their value where they have
one, else on the bottom edge of the panel (a cross-hatched cell in a heat map). Axes carry
units: the varied variables' from ``sweep.json`` (``units``, written by :func:`armcosim.sweep.sweep`),
a metric's from the paper that defines it (:func:`armcosim.papers.metric_unit`) or else the
unit of the variable it names (``final:controller.p_hat[1]`` is in the unit of
``controller.p_hat[1]``); ``[-]`` where none is known (a sweep written before units were
recorded, a user metric).

The axes are the keys of ``sweep.json``'s ``vary``: a tie (``controller.kp[1],controller.kp[2]``)
is one axis drawn against its first variable, a vector varied as a whole
(``controller.kv=[[20,20],[30,25]]``) is one categorical axis whose ticks are the vectors.
"""
from __future__ import annotations

import itertools
import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from .table import BASE_COLUMNS, read_table

__all__ = ["MAX_HEATMAPS_PER_PAIR", "SweepAxis", "is_sweep_dir", "metric_columns", "plot_sweep", "sweep_axes"]

#: Heat maps of one pair of axes at most (one per combination of the other axes' values).
MAX_HEATMAPS_PER_PAIR = 4
#: Lines per panel at most; beyond, the points are drawn without lines or legend.
MAX_LINES = 10


def is_sweep_dir(path: str | os.PathLike) -> bool:
    """True for a folder written by ``armcosim sweep --out`` (it has ``sweep.csv`` or ``sweep.journal``)."""
    p = Path(path)
    return p.is_dir() and ((p / "sweep.csv").is_file() or (p / "sweep.journal").is_file())


@dataclass(frozen=True)
class SweepAxis:
    """One axis of a sweep design as drawn.

    Attributes
    ----------
    name : str
        The axis as given to ``vary`` (``"controller.kp[1],controller.kp[2]"`` for a tie).
    column : str or tuple of str
        The table column(s) drawn: the first tied variable's (a vector varied whole: its elements).
    label : str
        ``"quantity [unit]"``.
    x : tuple of float
        Position of each row on the axis (``nan`` where the row has no value).
    ticks : tuple of str or None
        For a categorical axis (vectors), the label of each position ``0, 1, ...``.
    """

    name: str
    column: tuple[str, ...]
    label: str
    x: tuple[float, ...]
    ticks: tuple[str, ...] | None = None

    def levels(self) -> list[float]:
        """The distinct positions, ascending (``nan`` left out)."""
        return sorted({v for v in self.x if not math.isnan(v)})

    def value_text(self, x: float) -> str:
        """The value at position ``x`` as text (``kp = 100``)."""
        short = self.name.split(",")[0]
        if self.ticks is not None:
            return f"{short} = {self.ticks[int(x)]}"
        return f"{short} = {x:g}"


def _columns_of(name: str, columns: Sequence[str]) -> list[str]:
    if name in columns:
        return [name]
    return [c for c in columns if c.startswith(name + "[") and c.endswith("]")]


def _number(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _unit_label(quantity: str, unit: str | None) -> str:
    from ..figures import axis_label
    return axis_label(quantity, unit)


def sweep_axes(rows: Sequence[Mapping], columns: Sequence[str], meta: Mapping) -> list[SweepAxis]:
    """The axes of a sweep table: ``meta["vary"]``'s keys (``sweep.json``), else every column
    between the base columns and the first metric (a table written without ``sweep.json``)."""
    units = meta.get("units") or {}
    keys = list((meta.get("vary") or {}).keys())
    if not keys:
        keys = [c for c in columns if c not in BASE_COLUMNS and ":" not in c and "." in c]
    axes = []
    for key in keys:
        first = key.split(",")[0]
        cols = _columns_of(first, columns)
        if not cols:
            continue
        values = [tuple(_number(r.get(c)) for c in cols) for r in rows]
        ticks = None
        if len(cols) > 1 and not all(len(set(v)) == 1 for v in values if not any(map(math.isnan, v))):
            order = sorted({v for v in values if not any(map(math.isnan, v))})
            ticks = tuple("[" + ", ".join(f"{e:g}" for e in v) + "]" for v in order)
            x = tuple(float(order.index(v)) if v in order else math.nan for v in values)
        else:
            x = tuple(v[0] for v in values)
        quantity = first.split("[", 1)[0] if len(cols) > 1 else first
        if "," in key:
            quantity = " = ".join(key.split(","))
        axes.append(SweepAxis(key, tuple(cols), _unit_label(quantity, units.get(cols[0])), x, ticks))
    return axes


def metric_columns(rows: Sequence[Mapping], columns: Sequence[str], axes: Sequence[SweepAxis],
                   meta: Mapping | None = None) -> list[str]:
    """The metric columns: every column that is neither a base column nor a varied variable and
    holds a number in at least one row."""
    varied = set()
    for a in axes:
        for name in a.name.split(","):
            varied.update(_columns_of(name, columns))
    varied.update((meta or {}).get("vary", {}).keys())
    out = []
    for c in columns:
        if c in BASE_COLUMNS or c in varied:
            continue
        if any(isinstance(r.get(c), (int, float)) and not isinstance(r.get(c), bool)
               and math.isfinite(float(r.get(c))) for r in rows):
            out.append(c)
    return out


def metric_unit(column: str, units: Mapping[str, str]) -> str | None:
    """A metric's unit: the paper's word (:func:`armcosim.papers.metric_unit`), else that of the
    variable after the ``:`` (``final:c.x[1]``, ``max_abs_e:c.e[2]``, ``settle5:c.p#2`` without its ``#2``)."""
    from ..papers import metric_unit as paper_unit

    unit = paper_unit(column)
    if unit is not None:
        return unit
    if ":" in column:
        return units.get(re.sub(r"#\d+$", "", column.split(":", 1)[1]))
    return None


def _read(sweep_dir: Path) -> tuple[list[dict], list[str], dict]:
    from ..outputs import OutputError
    from ..safeio import read_regular

    table = sweep_dir / "sweep.csv"
    rows = read_table(table)
    if not rows:
        raise OutputError(sweep_dir, "the sweep table sweep.csv has no rows yet (a sweep still running writes it "
                                     "every few seconds; an interrupted one when it stops): nothing to plot")
    with table.open(newline="") as f:
        import csv
        columns = next(csv.reader(f))
    meta: dict = {}
    if (sweep_dir / "sweep.json").is_file():
        try:
            meta = json.loads(read_regular(sweep_dir / "sweep.json", "sweep.json"))
        except (OSError, ValueError):
            meta = {}
    return rows, columns, meta if isinstance(meta, dict) else {}


def plot_sweep(sweep_dir: str | os.PathLike, *, out: str | os.PathLike | None = None,
               metrics: Sequence[str] | None = None, overwrite: bool = False,
               notes: list[str] | None = None) -> list[Path]:
    """Write one PNG per metric of a sweep folder: against each axis, and heat maps over pairs of axes.

    Parameters
    ----------
    sweep_dir : path-like
        The folder of ``armcosim sweep --out`` (``sweep.csv``, ``sweep.json``).
    out : path-like, optional
        Where to write the PNGs; default ``sweep_dir/plots``.
    metrics : sequence of str, optional
        The metric columns to draw (default: every one, :func:`metric_columns`); an unknown
        name is a ``KeyError`` naming the columns there are.
    overwrite : bool
        Replace PNGs already there (default: refuse, :mod:`armcosim.outputs` policy).
    notes : list of str, optional
        Receives a line per failed run and per heat map left out.

    Returns
    -------
    list of pathlib.Path
        The PNGs written, one per metric (``<metric>.png``, made a plain file name).
    """
    from ..outputs import OutputError, prepare_output_dir, save_png
    from ..safeio import safe_filename

    sweep_dir = Path(sweep_dir)
    rows, columns, meta = _read(sweep_dir)
    axes = sweep_axes(rows, columns, meta)
    if not axes:
        raise OutputError(sweep_dir, "sweep.csv has no varied column (and sweep.json no 'vary'): nothing to plot "
                                     "against")
    found = metric_columns(rows, columns, axes, meta)
    empty = [c for c in columns if c not in found and ":" in c and c not in BASE_COLUMNS]
    if empty and notes is not None and not metrics:
        notes.append(f"no run has a value of {', '.join(empty)}: not drawn")
    if metrics:
        unknown = [m for m in metrics if m not in found]
        if unknown:
            raise KeyError(f"{', '.join(map(repr, unknown))}: not a metric column of {sweep_dir / 'sweep.csv'} "
                           f"(metrics: {', '.join(found) or 'none'})")
        found = list(metrics)
    failed = [i for i, r in enumerate(rows) if r.get("status") != "ok"]
    if notes is not None:
        for i in failed:
            r = rows[i]
            notes.append(f"run {r.get('run')} ({', '.join(a.value_text(a.x[i]) for a in axes)}) "
                         f"{r.get('status')}: {r.get('message') or 'no message'}")
    units = meta.get("units") or {}
    if not units and notes is not None:
        notes.append(f"{sweep_dir / 'sweep.json'} records no units (written by an older armcosim): axes say [-]")
    figs = [(m, _metric_figure(rows, axes, m, _unit_label(m, metric_unit(m, units)), failed, sweep_dir.name, notes))
            for m in found]
    target = Path(out) if out is not None else sweep_dir / "plots"
    stems = [safe_filename(m) for m, _ in figs]
    existing = sorted(p.name for p in target.glob("*.png")) if target.is_dir() else []
    lock = prepare_output_dir(target, existing=[s + ".png" for s in stems if s + ".png" in existing],
                              overwrite=overwrite, what="plots folder")
    from ..figures import pyplot
    paths = []
    try:
        for stem, (_, fig) in zip(stems, figs):
            paths.append(save_png(fig, target / f"{stem}.png"))
            pyplot().close(fig)
    finally:
        lock.release()
    return paths


def _groups(rows, axes, keep: SweepAxis) -> dict[tuple, list[int]]:
    """Row indices by the values of every axis but ``keep``."""
    others = [a for a in axes if a is not keep]
    groups: dict[tuple, list[int]] = {}
    for i in range(len(rows)):
        groups.setdefault(tuple(a.x[i] for a in others), []).append(i)
    return dict(sorted(groups.items(), key=lambda kv: tuple(-math.inf if math.isnan(v) else v for v in kv[0])))


def _metric_figure(rows, axes, metric: str, ylabel: str, failed: list[int], context: str, notes):
    from ..figures import figure_title, pyplot

    plt = pyplot()
    y = [_number(r.get(metric)) for r in rows]
    pairs = list(itertools.combinations(axes, 2))
    maps = []
    for a, b in pairs:
        rest = [c for c in axes if c is not a and c is not b]
        combos = sorted({tuple(c.x[i] for c in rest) for i in range(len(rows))})
        if len(combos) > MAX_HEATMAPS_PER_PAIR and notes is not None:
            notes.append(f"{metric}: heat maps of {a.name} x {b.name} for the first {MAX_HEATMAPS_PER_PAIR} of "
                         f"{len(combos)} combinations of the other axes only")
        maps += [(a, b, rest, combo) for combo in combos[:MAX_HEATMAPS_PER_PAIR]]
    n = len(axes) + len(maps)
    ncols = 1 if n == 1 else 2
    nrows = math.ceil(n / ncols)
    fig, grid = plt.subplots(nrows, ncols, figsize=(6.8 * ncols, 4.0 * nrows), squeeze=False, layout="constrained")
    panels = list(grid.ravel())
    for ax, axis in zip(panels, axes):
        _line_panel(ax, rows, axes, axis, y, ylabel, failed)
    for ax, (a, b, rest, combo) in zip(panels[len(axes):], maps):
        _heat_panel(fig, ax, rows, a, b, rest, combo, y, ylabel, failed)
    for ax in panels[n:]:
        ax.set_visible(False)
    fig.suptitle(figure_title(metric, f"sweep {context} ({len(rows)} runs, {len(failed)} failed)"))
    return fig


def _line_panel(ax, rows, axes, axis: SweepAxis, y, ylabel: str, failed: list[int]) -> None:
    from matplotlib.transforms import blended_transform_factory

    groups = _groups(rows, axes, axis)
    others = [a for a in axes if a is not axis]
    styles = ["-", "--", "-.", ":"]
    markers = ["o", "s", "^", "v", "D", "P", "X", "*", "<", ">"]
    if len(groups) <= MAX_LINES:
        for k, (key, idx) in enumerate(groups.items()):
            idx = sorted(idx, key=lambda i: axis.x[i])
            ok = [i for i in idx if i not in failed]
            if not ok:
                continue
            label = ", ".join(o.value_text(v) for o, v in zip(others, key)) or None
            ax.plot([axis.x[i] for i in ok], [y[i] for i in ok], ls=styles[k % len(styles)],
                    marker=markers[k % len(markers)], ms=5, mfc="none", lw=1.2, label=label)
    else:
        ok = [i for i in range(len(rows)) if i not in failed]
        ax.plot([axis.x[i] for i in ok], [y[i] for i in ok], "o", ms=3, alpha=0.6,
                label=f"{len(rows)} runs ({len(groups)} combinations of the other axes)")
    bad = [i for i in failed if not math.isnan(axis.x[i])]
    if bad:
        with_value = [i for i in bad if math.isfinite(y[i])]
        without = [i for i in bad if not math.isfinite(y[i])]
        if with_value:
            ax.plot([axis.x[i] for i in with_value], [y[i] for i in with_value], "x", color="red", ms=9, mew=2,
                    label="failed run")
        if without:
            edge = blended_transform_factory(ax.transData, ax.transAxes)
            ax.plot([axis.x[i] for i in without], [0.03] * len(without), "x", color="red", ms=9, mew=2,
                    transform=edge, clip_on=False, label="failed run (no value)")
    if axis.ticks is not None:
        ax.set_xticks(range(len(axis.ticks)), axis.ticks)
    elif _geometric(axis.levels()):
        ax.set_xscale("log")
    ax.set(xlabel=axis.label, ylabel=ylabel)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)


def _geometric(levels: Sequence[float]) -> bool:
    """Positive values spanning more than a factor 50: drawn on a log axis."""
    return len(levels) > 1 and levels[0] > 0 and levels[-1] / levels[0] > 50


def _heat_panel(fig, ax, rows, a: SweepAxis, b: SweepAxis, rest, combo, y, zlabel: str, failed: list[int]) -> None:
    import numpy as np

    xs, ys = a.levels(), b.levels()
    z = np.full((len(ys), len(xs)), np.nan)
    bad = np.zeros_like(z, dtype=bool)
    for i in range(len(rows)):
        if tuple(c.x[i] for c in rest) != combo or math.isnan(a.x[i]) or math.isnan(b.x[i]):
            continue
        r, c = ys.index(b.x[i]), xs.index(a.x[i])
        z[r, c] = y[i]
        bad[r, c] = i in failed
    mesh = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5,
                         np.ma.masked_invalid(np.where(bad, np.nan, z)), shading="flat", cmap="viridis")
    for r, c in zip(*np.nonzero(bad | np.isnan(z))):
        ax.add_patch(_hatched(c, r, failed=bool(bad[r, c])))
    ax.set_xticks(range(len(xs)), a.ticks if a.ticks is not None else [f"{v:g}" for v in xs],
                  rotation=45 if len(xs) > 6 else 0)
    ax.set_yticks(range(len(ys)), b.ticks if b.ticks is not None else [f"{v:g}" for v in ys])
    ax.set(xlabel=a.label, ylabel=b.label)
    if rest:
        ax.set_title(", ".join(c.value_text(v) for c, v in zip(rest, combo)), fontsize=8)
    fig.colorbar(mesh, ax=ax, label=zlabel)


def _hatched(c: int, r: int, *, failed: bool):
    from matplotlib.patches import Rectangle

    return Rectangle((c - 0.5, r - 0.5), 1, 1, fill=False, hatch="xx" if failed else "..",
                     edgecolor="red" if failed else "0.6", lw=0)
