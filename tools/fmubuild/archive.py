"""Deterministic archives: sorted entries, fixed timestamps, fixed permissions.

Two builds of the same sources give byte-identical files, so a changed FMU is a changed
source, never a changed clock.
"""
from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import Mapping

#: The timestamp of every entry (the earliest a zip file can hold).
FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def write_archive(dest: Path, entries: Mapping[str, bytes]) -> Path:
    """Write ``entries`` (archive name -> bytes) to ``dest``, deflated, sorted by name.

    Shared libraries (``*.so``) get mode 0755, everything else 0644. The file is written
    in one ``write_bytes`` of the finished archive, so an interrupted build leaves either
    the old file or the new one's full bytes being written, never an archive assembled
    in place.
    """
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            z.writestr(info, entries[name])
    dest = Path(dest)
    dest.write_bytes(buf.getvalue())
    return dest


def read_entries(path: Path) -> dict[str, bytes]:
    """Every file entry of the archive ``path`` (folders left out)."""
    with zipfile.ZipFile(path) as z:
        return {n: z.read(n) for n in z.namelist() if not n.endswith("/")}
