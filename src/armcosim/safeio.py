"""Reading a user's file safely, and file names made from untrusted text (issue 18).

:func:`read_regular` reads a file that must be a regular file (a scenario, a ``run.json``,
a scenario named inside a ``run.json``): never a device, FIFO, socket or folder, and never
more than a size limit (``ARMCOSIM_MAX_TEXT_BYTES``, 128 MiB by default, see
:mod:`armcosim.archive`). A FIFO is opened without blocking and refused, not read. The file
type is checked on the opened descriptor, so a swap between check and read changes nothing.

:func:`safe_filename` makes one plain file name (no folder part, no leading dot) from any
text, e.g. a column name turned into a plot's file name.

Writing output files safely (locks, atomic replace, no symlink followed) is
:mod:`armcosim.outputs`.
"""
from __future__ import annotations

import os
import re
import stat
from pathlib import Path

from .errors import ArmCosimError

__all__ = ["FileRefused", "read_regular", "safe_filename"]

_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


class FileRefused(ArmCosimError, ValueError):
    """A file is not what it must be (a regular file, a real folder) or is too large."""


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symlink")):
        if test(mode):
            return name
    return "not a regular file"


def _text_limit() -> int:
    from .archive import get_limits
    return get_limits().max_text_bytes


def read_regular(path: str | os.PathLike, what: str = "file", *, max_bytes: int | None = None) -> bytes:
    """The bytes of ``path``, which must be a regular file of at most ``max_bytes``.

    ``max_bytes`` defaults to ``ARMCOSIM_MAX_TEXT_BYTES`` (128 MiB); ``0`` means no limit.
    Symlinks are followed (a scenario may be a link to a file), but what they lead to must be
    a regular file. Raises :class:`FileRefused` (also for a missing or unreadable file).
    """
    path = Path(path)
    limit = _text_limit() if max_bytes is None else max_bytes
    try:
        fd = os.open(path, os.O_RDONLY | _NONBLOCK | _CLOEXEC)
    except OSError as e:
        raise FileRefused(f"{path}: cannot read the {what}: {e.strerror or e}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise FileRefused(f"{path}: the {what} is {_kind(st.st_mode)}; expected a regular file")
    with os.fdopen(fd, "rb") as f:
        if limit and st.st_size > limit:
            raise FileRefused(f"{path}: the {what} is {st.st_size} bytes, more than the limit of {limit} "
                              "(set ARMCOSIM_MAX_TEXT_BYTES to allow more)")
        data = f.read(limit + 1) if limit else f.read()
        if limit and len(data) > limit:
            raise FileRefused(f"{path}: the {what} grew past the limit of {limit} bytes while being read")
        return data


_UNSAFE = re.compile(r"[^A-Za-z0-9._+\-\[\]=@,]+")


def safe_filename(text: str, *, suffix: str = "", max_len: int = 120) -> str:
    """A plain file name made from ``text``: other characters become ``_``, no leading dot.

    ``"/tmp/x.y"`` gives ``"tmp_x.y"``; ``".."`` gives ``"_"``; never empty, never a path.
    """
    parts = [p for p in re.split(r"[/\\]+", str(text)) if p not in ("", ".", "..")]
    name = _UNSAFE.sub("_", "_".join(parts)).strip("_") or "_"
    if name.startswith("."):
        name = "_" + name.lstrip(".")
    name = name[:max_len]
    return name + suffix
