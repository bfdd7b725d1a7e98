"""``armcosim plot RUN [RUN ...] [--vars NAME,...] [--out DIR]``: PNG figures of run folders.

One run and no ``--vars``: the paper's figures where they apply (else one figure per
component). ``--vars`` or several runs: one figure per variable (a vector's base name draws
its elements), every run overlaid with a legend naming the run and its overrides, applied
events marked, partial runs marked (:func:`armcosim.overlay.plot_variables`).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ArmCosimError

__all__ = ["PlotError", "add_parser", "run"]


class PlotError(ArmCosimError, ValueError):
    """A variable to plot that none of the runs recorded (exit 2)."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "plot", help="write PNG figures of runs: the paper's, or chosen variables of several runs overlaid",
        description="Write PNG figures of the run folders of 'armcosim run --out DIR'. One run without --vars: "
                    "the paper's figures where they apply (named for the scenario that ran). With --vars or "
                    "several runs: one figure per variable, the runs overlaid (legend: run and overrides), "
                    "event times as dotted lines, a partial run marked.")
    p.add_argument("run_dir", nargs="+", metavar="RUN", help="folder written by 'armcosim run --out'")
    p.add_argument("--vars", default=None, metavar="NAME,...",
                   help="comma-separated variables, e.g. controller.p_hat,plant.phi[1] (a vector's base name "
                        "draws every element); default with several runs: the scenario's [metadata].summary, "
                        "else every recorded variable")
    p.add_argument("--out", help="where to write the PNGs (default: RUN/plots for one run, ./plots for several)")
    p.add_argument("--overwrite", action="store_true", help="replace PNGs the plots folder already holds")
    p.add_argument("--no-events", action="store_true", help="do not mark event times")


def run(args: argparse.Namespace) -> int:
    notes: list[str] = []
    runs = list(args.run_dir)
    if len(runs) == 1 and args.vars is None:
        from ..plotting import plot_run
        paths = plot_run(runs[0], out_dir=args.out, overwrite=args.overwrite, notes=notes)
    else:
        from ..overlay import plot_variables
        from ..results import load

        names = [n.strip() for n in (args.vars or "").split(",") if n.strip()]
        out = Path(args.out) if args.out else (Path(runs[0]) / "plots" if len(runs) == 1 else Path("plots"))
        try:
            paths = plot_variables(runs, names, out=out, events=not args.no_events, overwrite=args.overwrite,
                                   notes=notes)
        except KeyError as e:
            raise PlotError(str(e.args[0]) if e.args else str(e)) from None
        for r in runs:
            res = load(r)
            if res.partial:
                notes.append(f"{r}: partial run ({'never finished' if res.never_finished else res.status}): "
                             f"{res.error or 'no message'}")
    for path in paths:
        print(path)
    for note in notes:
        print(f"armcosim plot: note: {note}", file=sys.stderr)
    return 0
