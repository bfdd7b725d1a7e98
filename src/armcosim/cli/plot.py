"""``armcosim plot RUN [RUN ...] [--vars 'a,b;c'] [--tmin T] [--tmax T] [--diff BASE] [--html] [--out DIR]``.

One run and no ``--vars``: the paper's figures where they apply (else one figure per
component). ``--vars`` or several runs: one figure per group of signals, every run overlaid
in its own line style, legends beside the axes (:func:`armcosim.overlay.plot_variables`).
A sweep folder (``armcosim sweep --out``): one figure per metric against each axis and heat
maps over pairs of axes (:func:`armcosim.sweep.plot.plot_sweep`). ``--html``: one
self-contained interactive HTML file of the runs instead (:func:`armcosim.interactive.write_html`).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ArmCosimError

__all__ = ["PlotError", "add_parser", "run"]


class PlotError(ArmCosimError, ValueError):
    """A variable to plot that none of the runs recorded, or options that do not go together (exit 2)."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "plot", help="write figures of runs (the paper's, or chosen signals of several runs overlaid), of a sweep "
                     "folder, or one interactive HTML file",
        description="Write PNG figures of the run folders of 'armcosim run --out DIR'. One run without --vars: "
                    "the paper's figures where they apply (named for the scenario that ran). With --vars or "
                    "several runs: one figure per group of signals, the runs overlaid (colour: signal, line "
                    "style: run; legend beside the axes), event times as dotted lines, a partial run marked. "
                    "A sweep folder (armcosim sweep --out DIR): one figure per metric, against each axis (a "
                    "line per value of the other axes) and as heat maps over pairs of axes, failed runs as red "
                    "crosses. --html: one self-contained HTML file (zoom, hover, every signal pickable).")
    p.add_argument("run_dir", nargs="+", metavar="RUN", help="folder written by 'armcosim run --out' (or one "
                                                            "sweep folder of 'armcosim sweep --out')")
    p.add_argument("--vars", default=None, metavar="'A,B;C'",
                   help="signals to draw: ';' separates figures, ',' the signals sharing one (an axes per unit), "
                        "e.g. 'plant.tip_y,trajectory.y_d;controller.p_hat[1:2]'. A name is a column "
                        "(plant.phi[1]), a vector's base name (its elements; those 0 throughout left out) or a "
                        "slot range base[lo:hi] (both included). Default with several runs: the scenario's "
                        "[metadata].summary, else every recorded variable")
    p.add_argument("--tmin", type=float, default=None, metavar="T", help="draw from t = T s on")
    p.add_argument("--tmax", type=float, default=None, metavar="T", help="draw up to t = T s")
    p.add_argument("--diff", default=None, metavar="BASELINE_RUN",
                   help="draw each run minus this run folder (same time grid), the largest difference noted")
    p.add_argument("--html", action="store_true",
                   help="write one interactive, self-contained HTML file (OUT/index.html; needs the 'html' extra)")
    p.add_argument("--metrics", default=None, metavar="NAME,...",
                   help="sweep folder: only these metric columns (default: every one)")
    p.add_argument("--out", help="where to write (default: RUN/plots for one run or a sweep, ./plots for several)")
    p.add_argument("--overwrite", action="store_true", help="replace files the plots folder already holds")
    p.add_argument("--no-events", action="store_true", help="do not mark event times")


def _problems(args) -> list[str]:
    problems = []
    if args.tmin is not None and args.tmax is not None and not args.tmin < args.tmax:
        problems.append(f"--tmin {args.tmin:g} must be below --tmax {args.tmax:g}")
    return problems


def run(args: argparse.Namespace) -> int:
    from ..sweep.plot import is_sweep_dir

    problems = _problems(args)
    if problems:
        raise PlotError("; ".join(problems))
    notes: list[str] = []
    runs = list(args.run_dir)
    sweeps = [r for r in runs if is_sweep_dir(r)]
    if sweeps:
        paths = _plot_sweep(args, runs, sweeps, notes)
    elif args.html:
        paths = _plot_html(args, runs, notes)
    elif len(runs) == 1 and args.vars is None and args.diff is None and args.tmin is None and args.tmax is None:
        if args.metrics is not None:
            raise PlotError("--metrics is for a sweep folder; use --vars to choose signals of a run")
        from ..plotting import plot_run
        paths = plot_run(runs[0], out_dir=args.out, overwrite=args.overwrite, notes=notes)
    else:
        paths = _plot_variables(args, runs, notes)
    for path in paths:
        print(path)
    for note in notes:
        print(f"armcosim plot: note: {note}", file=sys.stderr)
    return 0


def _plot_sweep(args, runs, sweeps, notes):
    if len(runs) > 1:
        raise PlotError(f"{sweeps[0]} is a sweep folder: plot it alone (armcosim plot {sweeps[0]}); several "
                        "runs are overlaid only from run folders")
    wrong = [o for o, v in (("--vars", args.vars), ("--diff", args.diff), ("--tmin", args.tmin),
                            ("--tmax", args.tmax), ("--html", args.html or None)) if v is not None]
    if wrong:
        raise PlotError(f"{', '.join(wrong)}: for run folders; {runs[0]} is a sweep folder (its metrics are drawn "
                        "against its axes; --metrics chooses them)")
    from ..sweep.plot import plot_sweep
    metrics = [m.strip() for m in args.metrics.split(",") if m.strip()] if args.metrics else None
    try:
        return plot_sweep(runs[0], out=args.out, metrics=metrics, overwrite=args.overwrite, notes=notes)
    except KeyError as e:
        raise PlotError(str(e.args[0]) if e.args else str(e)) from None


def _default_out(args, runs) -> Path:
    return Path(args.out) if args.out else (Path(runs[0]) / "plots" if len(runs) == 1 else Path("plots"))


def _plot_variables(args, runs, notes):
    from ..overlay import parse_groups, plot_variables
    from ..results import load

    try:
        paths = plot_variables(runs, parse_groups(args.vars or ""), out=_default_out(args, runs),
                               events=not args.no_events, overwrite=args.overwrite, notes=notes,
                               tmin=args.tmin, tmax=args.tmax, baseline=args.diff)
    except KeyError as e:
        raise PlotError(str(e.args[0]) if e.args else str(e)) from None
    except ValueError as e:
        if isinstance(e, ArmCosimError):
            raise
        raise PlotError(str(e)) from None
    for r in runs:
        res = load(r)
        if res.partial:
            notes.append(f"{r}: partial run ({res.state}): "
                         f"{res.error or 'no message'}")
    return paths


def _plot_html(args, runs, notes):
    if args.diff is not None:
        raise PlotError("--diff draws PNGs; the HTML view overlays the runs themselves (leave out --diff)")
    from ..interactive import write_html
    from ..overlay import parse_groups

    try:
        return [write_html(runs, _default_out(args, runs) / "index.html", show=parse_groups(args.vars or ""),
                           tmin=args.tmin, tmax=args.tmax, overwrite=args.overwrite, notes=notes)]
    except KeyError as e:
        raise PlotError(str(e.args[0]) if e.args else str(e)) from None
