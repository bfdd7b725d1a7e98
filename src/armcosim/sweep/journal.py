"""An append-only journal of finished runs: one flushed JSON line per run.

The sweep's source of truth (``DIR/sweep.journal``): every finished run appends one line
``{"key": ..., "row": {...}}`` with a single ``write`` and ``fsync``, so a crash, a
``SIGKILL`` or an FMU that calls ``abort()`` loses at most the run in flight; ``sweep.csv``
is derived from it (replaced atomically) and resume reads the journal, never the table.
A later line for a key replaces an earlier one (``--retry-failed``).  A last line cut by a
crash is cut off (``ftruncate``) when the journal is opened again, under the folder's lock.
Values are JSON (floats by their shortest round-trip repr; ``NaN`` as Python's json writes it).
"""
from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from ..outputs import OutputError, append_bytes, path_problem

__all__ = ["Journal", "read_journal"]

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


def _complete_lines(raw: bytes) -> tuple[list[bytes], int]:
    """The complete lines and the byte length they span (a cut last line excluded)."""
    end = raw.rfind(b"\n") + 1
    return raw[:end].splitlines(), end


def read_journal(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """``{key: row}`` of a journal (last line per key wins); ``{}`` if there is none.

    Raises
    ------
    OutputError
        The journal is not a regular file, unreadable, or has a damaged line before its end.
    """
    p = Path(path)
    if not os.path.lexists(p):
        return {}
    if p.is_symlink() or not p.is_file():
        raise OutputError(p, "is not a regular file (expected the sweep journal)")
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise path_problem(p, "read the sweep journal", e) from None
    return dict(_parse(p, _complete_lines(raw)[0]))


def _parse(p: Path, lines: list[bytes]) -> Iterator[tuple[str, dict]]:
    for i, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            doc = json.loads(line)
            key, row = doc["key"], doc["row"]
        except (ValueError, KeyError, TypeError) as e:
            raise OutputError(p, f"line {i} is damaged ({type(e).__name__}: {e}); the journal cannot be "
                                 f"resumed: move the folder aside or use --overwrite") from None
        yield str(key), row


class Journal:
    """Append finished runs to ``path`` (created if missing; a cut last line removed first).

    The caller holds the folder's lock (:class:`armcosim.outputs.DirLock`).
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.fd: int | None = None
        self.rows: dict[str, dict[str, Any]] = {}

    def open(self) -> "Journal":
        p = self.path
        if os.path.lexists(p) and (p.is_symlink() or not p.is_file()):
            raise OutputError(p, "is not a regular file (expected the sweep journal)")
        try:
            fd = os.open(p, os.O_RDWR | os.O_CREAT | _NOFOLLOW | _CLOEXEC, 0o644)
        except OSError as e:
            raise path_problem(p, "open the sweep journal", e) from None
        try:
            size = os.fstat(fd).st_size
            raw = os.pread(fd, size, 0) if size else b""
            lines, end = _complete_lines(raw)
            self.rows = dict(_parse(p, lines))
            if end != size:                       # a line cut by a crash: not a finished run
                os.ftruncate(fd, end)
            os.lseek(fd, 0, os.SEEK_END)
        except OSError as e:
            os.close(fd)
            raise path_problem(p, "read the sweep journal", e) from None
        except BaseException:
            os.close(fd)
            raise
        self.fd = fd
        return self

    def append(self, key: str, row: Mapping[str, Any]) -> None:
        """One line, one ``write``, then ``fsync``: the run is on disk when this returns."""
        if self.fd is None:
            raise RuntimeError("Journal.append before open()")
        line = (json.dumps({"key": key, "row": dict(row)}, default=str, separators=(",", ":")) + "\n").encode()
        append_bytes(self.fd, line, self.path)
        try:
            os.fsync(self.fd)
        except OSError as e:
            raise path_problem(self.path, "write the sweep journal", e, during_run=True) from None
        self.rows[key] = dict(row)

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> "Journal":
        return self.open() if self.fd is None else self

    def __exit__(self, *exc) -> None:
        self.close()
