"""``armcosim crosscheck DIR...``: FMUs in the FMI Cross-Check layout, run alone and judged with fmpy's rule."""
from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "crosscheck", help="run FMUs in the FMI Cross-Check layout and judge them with fmpy's rule",
        description="For every X.fmu below the folders given that has X_ref.opt and X_ref.csv beside it (and "
                    "maybe X_in.csv): run it alone with the options file's start, stop, step and RelTol, the input "
                    "file driving its inputs, and judge every reference signal with fmpy.util.validate_result "
                    "(pass: no sample outside fmpy's band). A folder below 'me' runs as model exchange, below 'cs' "
                    "as co-simulation. Exit 0 when all pass, 1 when one fails, 2 when none was found.")
    p.add_argument("folders", nargs="+", type=Path, help="folders (searched recursively) or X.fmu files")


def run(args) -> int:
    from ..crosscheck import find_models, run_model

    models = find_models(args.folders)
    if not models:
        print(f"armcosim crosscheck: error: no X.fmu with X_ref.opt and X_ref.csv beside it below "
              f"{', '.join(map(str, args.folders))}", file=sys.stderr)
        return 2
    results = []
    for fmu in models:
        r = run_model(fmu)
        print(r.line(), flush=True)
        results.append(r)
    passed = sum(r.passed for r in results)
    print(f"{passed} of {len(results)} passed")
    return 0 if passed == len(results) else 1
