#!/usr/bin/env python3
"""Build every armcosim FMU into ``build/fmus/`` (or ``--out DIR``).

The pythonfmu slaves ``fmus/*_fmu.py`` (with the equations of ``src/armcosim/models`` and
``fmus/armcosim_fmu_support.py`` bundled, so an FMU needs only a Python 3 with numpy) and
the hand-written C FMUs of ``fmus/c/``; every modelDescription complete (units,
dependencies, InitialUnknowns, a GUID hashed from the interface), every archive
byte-identical from one build to the next, each checked with ``fmpy validate``.
The library is ``tools/fmubuild/``.

Usage: ``python3 build_fmus.py [--out DIR] [--only NAME ...] [--no-validate] [--quiet]``
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))
from fmubuild.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
