"""The extraction cache: each FMU file is unzipped once per process (keyed by its content hash).

The folders are kept until the process exits: pythonfmu keeps the slave modules it
imported from an FMU's ``resources`` in ``sys.modules`` for the process lifetime.
"""
from __future__ import annotations

import threading
from pathlib import Path

from ...archive import ArchiveError, extract_fmu, make_extraction_dir
from ...safeio import FileRefused, copy_hashed

__all__ = ["extract"]

_EXTRACT_ROOT: Path | None = None
_EXTRACTED: dict[str, Path] = {}
_EXTRACT_LOCK = threading.Lock()


def extract(fmu_path: Path, sha256: str) -> Path:
    """Extract an FMU once per process (keyed by content hash ``sha256``, which the bytes
    extracted must have: :class:`~armcosim.archive.ArchiveError` otherwise); removed at exit."""
    global _EXTRACT_ROOT
    with _EXTRACT_LOCK:
        if sha256 in _EXTRACTED and _EXTRACTED[sha256].is_dir():
            return _EXTRACTED[sha256]
        if _EXTRACT_ROOT is None:
            _EXTRACT_ROOT = make_extraction_dir("armcosim-fmus-")    # removed at exit and on SIGTERM
        # the bytes extracted are the bytes hashed: the FMU is copied into the private folder
        # while it is hashed, and extracted from that copy (issue 26: a file swapped after the
        # scenario was checked is refused, never loaded)
        copy = _EXTRACT_ROOT / f"{sha256[:16]}.fmu"
        try:
            got = copy_hashed(fmu_path, copy, "FMU")
            if got != sha256:
                raise ArchiveError(f"{fmu_path}: the FMU changed after it was checked (sha256 {got[:12]}..., "
                                   f"checked {sha256[:12]}...); refusing to load it")
            dest = extract_fmu(copy, _EXTRACT_ROOT / sha256[:16], name=fmu_path)   # untrusted: checked names, caps
        except FileRefused as e:
            raise ArchiveError(str(e)) from None
        except OSError as e:            # the temporary folder is full, over the file-size limit ...
            from ...outputs import os_reason
            raise ArchiveError(f"{fmu_path}: cannot extract the FMU into the temporary folder {_EXTRACT_ROOT}: "
                               f"{os_reason(e)} (free some space or set TMPDIR to another folder)") from None
        finally:
            copy.unlink(missing_ok=True)
        _EXTRACTED[sha256] = dest
        return dest
