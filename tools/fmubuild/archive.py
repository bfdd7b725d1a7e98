"""Deterministic archives for the FMUs: armcosim's one writer (``armcosim.archive.zip_bytes``).

Sorted entries, fixed timestamps, fixed permissions: two builds of the same sources give
byte-identical files, so a changed FMU is a changed source, never a changed clock. The
writer lives in the package (SSP export uses it too; the installed package cannot import
``tools/``); this module writes its bytes to a file and reads archives back.
"""
from __future__ import annotations

import sys
import zipfile
from pathlib import Path
from typing import Mapping

from .paths import ROOT

try:
    from armcosim.archive import FIXED_ZIP_TIME, zip_bytes
except ImportError:   # a checkout whose package is not installed: use its sources
    sys.path.insert(0, str(ROOT / "src"))
    from armcosim.archive import FIXED_ZIP_TIME, zip_bytes

__all__ = ["FIXED_ZIP_TIME", "read_entries", "write_archive"]


def write_archive(dest: Path, entries: Mapping[str, bytes]) -> Path:
    """Write ``entries`` (archive name -> bytes) to ``dest`` with :func:`armcosim.archive.zip_bytes`.

    The file is written in one ``write_bytes`` of the finished archive, so an interrupted
    build leaves either the old file or the new one's full bytes being written, never an
    archive assembled in place.
    """
    dest = Path(dest)
    dest.write_bytes(zip_bytes(entries))
    return dest


def read_entries(path: Path) -> dict[str, bytes]:
    """Every file entry of the archive ``path`` (folders left out)."""
    with zipfile.ZipFile(path) as z:
        return {n: z.read(n) for n in z.namelist() if not n.endswith("/")}
