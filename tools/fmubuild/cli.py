"""The command line of ``build_fmus.py`` and ``build_c_fmus.py``."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import validate
from .c_fmus import build_c_fmus
from .c_models import MODELS as C_MODELS
from .model_description import BuildError
from .paths import ROOT
from .python_fmus import build_python_fmus, slave_sources

DEFAULT_OUT = ROOT / "build" / "fmus"


def _shown(path: Path) -> Path:
    """``path`` as a user finds it: relative to the current folder when under it, else absolute."""
    path = Path(path).resolve()
    try:
        return path.relative_to(Path.cwd().resolve())
    except ValueError:
        return path


def _report(fmus, out: Path, *, check: bool, quiet: bool) -> int:
    failures = 0
    for fmu in fmus:
        problems = validate(fmu) if check else []
        if problems:
            failures += 1
            print(f"build_fmus: {fmu.name}: fmpy validate found problems:", file=sys.stderr)
            for p in problems:
                print(f"  - {p}", file=sys.stderr)
        elif not quiet:
            print(f"built {_shown(fmu)}")
    return failures


def main(argv=None) -> int:
    """``build_fmus.py [--out DIR] [--only NAME ...] [--no-validate] [--quiet]``: every FMU."""
    ap = argparse.ArgumentParser(description="Build every armcosim FMU (pythonfmu slaves and C FMUs).")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    ap.add_argument("--only", nargs="*", help="build only these (slave file stem or model name)")
    ap.add_argument("--no-validate", action="store_true", help="skip fmpy's validation")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    c_models = [m for m in C_MODELS if not args.only or m.identifier in args.only]
    if not slave_sources(args.only) and not c_models:
        print("build_fmus: no FMU matched", file=sys.stderr)
        return 2
    failures = 0
    try:
        fmus = build_python_fmus(args.out, args.only) if slave_sources(args.only) else []
        failures += _report(fmus, args.out, check=not args.no_validate, quiet=args.quiet)
    except BuildError as exc:
        print(f"build_fmus: {exc}", file=sys.stderr)
        return 1
    try:
        fmus = build_c_fmus(args.out, c_models) if c_models else []
        failures += _report(fmus, args.out, check=not args.no_validate, quiet=args.quiet)
    except BuildError as exc:
        failures += 1
        print(f"build_fmus: C FMUs: {exc}", file=sys.stderr)
    return 1 if failures else 0


def main_c(argv=None) -> int:
    """``build_c_fmus.py [--out DIR] [--no-validate] [--quiet]``: the C FMUs only."""
    ap = argparse.ArgumentParser(description="Build the hand-written C FMUs of fmus/c/.")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    ap.add_argument("--no-validate", action="store_true", help="skip fmpy's validation")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    try:
        fmus = build_c_fmus(args.out)
    except BuildError as exc:
        print(f"build_c_fmus: {exc}", file=sys.stderr)
        return 1
    return 1 if _report(fmus, args.out, check=not args.no_validate, quiet=args.quiet) else 0
