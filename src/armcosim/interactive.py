"""One self-contained interactive HTML file of runs (``armcosim plot RUN ... --html``, :func:`armcosim.api.plot_html`).

Written with plotly (the optional extra ``html``), its JavaScript inlined, so the file opens
offline in any browser with no server and no network: zoom (drag a box, double-click to
reset; a range slider under the time axis), pan, a cursor (``hovermode="x unified"``: a
vertical line and every visible signal's value and unit at the time under the mouse), and
every recorded numeric signal of every run as a legend entry: the signals asked for (``show``,
default the scenario's ``[metadata].summary``) are drawn when the page opens, the others are
one click away in the legend (double-click an entry: that signal alone). Several runs are
overlaid, one dash style per run (:data:`DASHES`, solid first), one colour per signal.
A signal longer than :data:`MAX_POINTS` rows is thinned to every k-th row (the last kept; a note
says so); the file then says so in its title.
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

__all__ = ["DASHES", "MAX_POINTS", "html_figure", "write_html"]

#: Dash style of run 1, 2, ... (plotly names).
DASHES = ("solid", "dash", "dot", "dashdot", "longdash", "longdashdot")
#: Rows per trace at most (beyond, every k-th row is drawn).
MAX_POINTS = 50_000


def _plotly():
    try:
        import plotly.graph_objects as go
    except ImportError:
        from .errors import ArmCosimError

        class MissingExtra(ArmCosimError, ImportError):
            pass
        raise MissingExtra("--html needs plotly, of the optional extra 'html': pip install -e '.[html]'") from None
    return go


def html_figure(results: Sequence, *, show: Sequence = (), tmin: float | None = None, tmax: float | None = None,
                notes: list[str] | None = None):
    """The plotly ``Figure`` of :func:`write_html` (see there for the parameters)."""
    import numpy as np

    from .overlay import as_result, run_label, time_window, default_names, select_columns

    go = _plotly()
    pairs = [as_result(r) for r in results]
    res = [r for r, _ in pairs]
    if not res:
        raise ValueError("plot_html: no results given")
    seen: dict[str, int] = {}
    labels = [run_label(r, folder, seen) for r, folder in pairs]
    wanted = [n for g in (list(show) or default_names(res)) for n in ([g] if isinstance(g, str) else g)]
    missing = [n for n in wanted if not any(select_columns(r, n) for r in res)]
    if missing:
        from .results import suggest_column
        raise KeyError("; ".join(f"{n!r} is not recorded in any of the runs{suggest_column(n, res[0].columns)}"
                                 for n in missing))
    visible = {c for r in res for n in wanted for c in select_columns(r, n)}
    signals: list[str] = []
    for r in res:
        signals += [c for c in r.columns[1:] if c not in signals and r.data.dtype[c].kind in "biuf"]
    colour = {c: i for i, c in enumerate(signals)}
    fig = go.Figure()
    thinned = False
    for i, (r, lab) in enumerate(zip(res, labels)):
        keep = time_window(r, tmin, tmax)
        idx = np.flatnonzero(keep)
        if len(idx) > MAX_POINTS:
            step = -(-len(idx) // MAX_POINTS)
            idx = np.unique(np.append(idx[::step], idx[-1]))
            thinned = True
            if notes is not None:
                notes.append(f"{lab}: {int(keep.sum())} rows thinned to every {step}th for the HTML view")
        t = r.time[idx]
        for c in r.columns[1:]:
            if r.data.dtype[c].kind not in "biuf":
                continue
            unit = r.units.get(c, "") or "-"
            name = f"{lab}: {c} [{unit}]" if len(res) > 1 else f"{c} [{unit}]"
            fig.add_trace(go.Scatter(
                x=t, y=np.asarray(r.data[c][idx], dtype=float), mode="lines", name=name,
                legendgroup=c, line={"dash": DASHES[i % len(DASHES)], "width": 2.4 if i == 0 else 1.6,
                                     "color": _colour(colour[c])},
                visible=True if c in visible else "legendonly",
                hovertemplate=f"%{{y:.9g}} {unit}<extra>{name}</extra>"))
    title = f"{labels[0] if len(res) == 1 else f'{len(res)} runs'}"
    fig.update_layout(
        title={"text": title + (" (long signals thinned)" if thinned else ""), "x": 0.01},
        hovermode="x unified", template="plotly_white", height=720,
        legend={"title": {"text": "signals (click: show/hide, double-click: alone)"}, "font": {"size": 10},
                "x": 1.02, "xanchor": "left", "y": 1.0, "yanchor": "top"},
        margin={"l": 70, "r": 20, "t": 60, "b": 50},
        xaxis={"title": {"text": "time [s]"}, "showspikes": True, "spikemode": "across", "spikesnap": "cursor",
               "spikethickness": 1, "spikedash": "solid", "rangeslider": {"visible": True, "thickness": 0.06}},
        yaxis={"title": {"text": "value [unit in legend and cursor]"}, "showspikes": True, "spikethickness": 1})
    return fig


def _colour(k: int) -> str:
    """The k-th of plotly's qualitative palettes (10 + 10 + 10 distinct colours, then again)."""
    from plotly.colors import qualitative

    palette = qualitative.Plotly + qualitative.D3 + qualitative.Dark24
    return palette[k % len(palette)]


def write_html(results: Sequence, path: str | os.PathLike, *, show: Sequence = (), tmin: float | None = None,
               tmax: float | None = None, overwrite: bool = False, notes: list[str] | None = None) -> Path:
    """Write one self-contained, offline HTML file of ``results`` overlaid.

    Parameters
    ----------
    results : sequence
        ``SimulationResult`` objects or run folders.
    path : path-like
        The file to write (its folder is created; an existing file is kept unless ``overwrite``).
    show : sequence, optional
        Signals drawn when the page opens (names or groups of names as for
        :func:`armcosim.overlay.plot_variables`); the others are in the legend, hidden.
    tmin, tmax : float, optional
        Time window (s).
    overwrite : bool
        Replace an existing file.
    notes : list of str, optional
        Receives a line per thinned run.

    Returns
    -------
    pathlib.Path
        The file written (atomically).

    Raises
    ------
    KeyError
        A name in ``show`` that no run recorded.
    OutputError
        The file exists (without ``overwrite``), or the folder cannot be used.
    """
    from .outputs import OutputError, atomic_write, prepare_output_dir

    fig = html_figure(results, show=show, tmin=tmin, tmax=tmax, notes=notes)
    path = Path(path)
    lock = prepare_output_dir(path.parent, existing=[path.name] if path.exists() else [], overwrite=overwrite,
                              what="plots folder")
    try:
        text = fig.to_html(include_plotlyjs=True, full_html=True, config={"displaylogo": False, "responsive": True,
                                                                          "scrollZoom": True})
        if "<script src=" in text:
            raise OutputError(path, "the HTML would load a script from elsewhere; refusing (plotly changed?)")
        return atomic_write(path, text)
    finally:
        lock.release()
