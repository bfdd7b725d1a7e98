"""``armcosim plot RUN_DIR``: PNG figures of a run folder."""
from __future__ import annotations

import argparse
import sys

from ..plotting import plot_run

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("plot", help="write PNG figures of a run folder",
                              description="Write PNG figures (the paper's figures where they apply) "
                                          "of the results of 'armcosim run --out DIR'.")
    p.add_argument("run_dir", help="folder written by 'armcosim run --out'")
    p.add_argument("--out", help="where to write the PNGs (default RUN_DIR/plots)")
    p.add_argument("--overwrite", action="store_true", help="replace PNGs the plots folder already holds")


def run(args: argparse.Namespace) -> int:
    notes: list[str] = []
    for path in plot_run(args.run_dir, out_dir=args.out, overwrite=args.overwrite, notes=notes):
        print(path)
    for note in notes:
        print(f"armcosim plot: note: {note}", file=sys.stderr)
    return 0
