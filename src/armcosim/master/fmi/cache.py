"""The extraction cache: each FMU file is unzipped once per process (keyed by its content hash).

The folders are kept until the process exits: pythonfmu keeps the slave modules it
imported from an FMU's ``resources`` in ``sys.modules`` for the process lifetime.
"""
from __future__ import annotations

import threading
from pathlib import Path

from ...archive import extract_fmu, make_extraction_dir

__all__ = ["extract"]

_EXTRACT_ROOT: Path | None = None
_EXTRACTED: dict[str, Path] = {}
_EXTRACT_LOCK = threading.Lock()


def extract(fmu_path: Path, sha256: str) -> Path:
    """Extract an FMU once per process (keyed by content hash); removed at exit."""
    global _EXTRACT_ROOT
    with _EXTRACT_LOCK:
        if sha256 in _EXTRACTED and _EXTRACTED[sha256].is_dir():
            return _EXTRACTED[sha256]
        if _EXTRACT_ROOT is None:
            _EXTRACT_ROOT = make_extraction_dir("armcosim-fmus-")    # removed at exit and on SIGTERM
        dest = extract_fmu(fmu_path, _EXTRACT_ROOT / sha256[:16])   # untrusted archive: checked names, caps
        _EXTRACTED[sha256] = dest
        return dest
