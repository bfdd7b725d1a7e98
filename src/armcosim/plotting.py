"""PNG figures from a run's ``results.csv`` (``armcosim plot RUN_DIR``).

Figure sets are chosen from the columns present: every :class:`~armcosim.figures.FigureSet`
the papers offer (:func:`armcosim.papers.figure_sets`) whose detector accepts the run writes
its figures (for a Fotouhi run the paper's figures 3-10, for a Ge run figures 4-6 or 7-12).
A run no set recognises gets one figure per component with its outputs
(:func:`~armcosim.figures.generic_figures`). A run of ``algorithm = "adaptive"`` also gets
``step_size.png``, its steps h(t) (:func:`~armcosim.figures.step_size_figure`).
"""
from __future__ import annotations

from pathlib import Path

from .figures import generic_figures
from .papers import figure_sets

__all__ = ["plot_run"]


def plot_run(run_dir: str | Path, *, out_dir: str | Path | None = None, overwrite: bool = False,
             notes: list[str] | None = None) -> list[Path]:
    """Write the figures of a run folder: a paper's figure set if one recognises the columns, else generic ones.

    Parameters
    ----------
    run_dir : path-like
        The run folder, read with :func:`armcosim.results.load` (a run that failed, was
        interrupted or never finished is plotted, marked "partial" in the titles).
    out_dir : path-like, optional
        Where to write the PNGs; default ``run_dir/plots``.
    overwrite : bool
        Replace PNGs already there (default: refuse, :mod:`armcosim.outputs` policy).
    notes : list of str, optional
        Receives a line for a partial run.

    Returns
    -------
    list of pathlib.Path
        The PNGs written.

    Raises
    ------
    OutputError
        The run recorded no rows, or the plots folder cannot be used.
    """
    from .outputs import OutputError, prepare_output_dir
    from .results import load

    run_dir = Path(run_dir)
    res = load(run_dir)
    data = res.data
    columns = list(data.dtype.names)
    if len(data) == 0:
        raise OutputError(run_dir, f"the run recorded no rows (status {res.status}); nothing to plot")
    title = res.label                     # the scenario that ran and its overrides
    if res.partial:
        why = res.state
        title = f"{title} (partial: {why}, to t = {data['time'][-1]:.6g} s)"
        if notes is not None:
            notes.append(f"{run_dir}: partial run ({why}): {res.error or 'no message'}; plotting the "
                         f"{len(data)} rows up to t = {data['time'][-1]:.9g} s")
    out = Path(out_dir) if out_dir else run_dir / "plots"
    if not out_dir and out.is_symlink():       # the folder we create: never one planted in the run folder
        raise OutputError(out, "is a symbolic link, not a folder armcosim made; refusing to write through it "
                               "(remove it, or give --out)")
    existing = sorted(p.name for p in out.glob("*.png")) if out.is_dir() else []
    lock = prepare_output_dir(out, existing=existing, overwrite=overwrite, what="plots folder")
    made = []
    try:
        for fs in figure_sets():
            if fs.detect(columns):
                made += fs.make(data, columns, out, title, run_dir)
        if not made:
            made += generic_figures(data, columns, out, title, res.units)
        adaptive = (res.metadata or {}).get("adaptive")
        if adaptive and adaptive.get("steps", {}).get("rows"):
            from .figures import step_size_figure
            made.append(step_size_figure(adaptive, out, title))
    finally:
        lock.release()
    return made
