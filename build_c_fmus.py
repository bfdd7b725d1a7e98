#!/usr/bin/env python3
"""Build only the hand-written C FMUs (``fmus/c/``) into ``build/fmus/`` (or ``--out DIR``).

``build_fmus.py`` builds these too; this entry point is for working on the C sources. From
Python: ``build_c_fmus(out_dir) -> list[Path]``. The library is ``tools/fmubuild/``.

Usage: ``python3 build_c_fmus.py [--out DIR] [--no-validate] [--quiet]``
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "tools"))
from fmubuild.c_fmus import build_c_fmus  # noqa: E402,F401
from fmubuild.cli import main_c  # noqa: E402

if __name__ == "__main__":
    sys.exit(main_c())
