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

__all__ = ["FileRefused", "copy_hashed", "private_dir", "read_regular", "safe_filename", "sha256_file",
           "unsafe_location"]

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
    fd, st = _open_regular(path, what)
    with os.fdopen(fd, "rb") as f:
        if limit and st.st_size > limit:
            raise FileRefused(f"{path}: the {what} is {st.st_size} bytes, more than the limit of {limit} "
                              "(set ARMCOSIM_MAX_TEXT_BYTES to allow more)")
        data = f.read(limit + 1) if limit else f.read()
        if limit and len(data) > limit:
            raise FileRefused(f"{path}: the {what} grew past the limit of {limit} bytes while being read")
        return data


def _open_regular(path: Path, what: str) -> tuple[int, os.stat_result]:
    """A read descriptor of ``path`` (a FIFO opened without blocking) and its ``fstat``; regular files only."""
    try:
        fd = os.open(path, os.O_RDONLY | _NONBLOCK | _CLOEXEC)
    except OSError as e:
        raise FileRefused(f"{path}: cannot read the {what}: {e.strerror or e}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise FileRefused(f"{path}: the {what} is {_kind(st.st_mode)}; expected a regular file")
    return fd, st


def _stream(fd: int, st: os.stat_result, path: Path, what: str, max_bytes: int, out=None) -> str:
    """SHA-256 of what ``fd`` holds, read in 1 MiB chunks (written to ``out`` too, if given)."""
    import hashlib
    if max_bytes and st.st_size > max_bytes:
        os.close(fd)
        raise FileRefused(f"{path}: the {what} is {st.st_size} bytes, more than the limit of {max_bytes} "
                          "(set ARMCOSIM_MAX_ARCHIVE_BYTES to allow more)")
    h = hashlib.sha256()
    n = 0
    with os.fdopen(fd, "rb") as f:
        while chunk := f.read(1 << 20):
            n += len(chunk)
            if max_bytes and n > max_bytes:
                raise FileRefused(f"{path}: the {what} grew past the limit of {max_bytes} bytes while being read")
            h.update(chunk)
            if out is not None:
                out.write(chunk)
    return h.hexdigest()


def _archive_limit() -> int:
    from .archive import get_limits
    return get_limits().max_bytes


def sha256_file(path: str | os.PathLike, what: str = "file", *, max_bytes: int | None = None) -> str:
    """SHA-256 (hex) of a regular file, streamed (never the whole file in memory).

    ``max_bytes`` defaults to ``ARMCOSIM_MAX_ARCHIVE_BYTES`` (1 GiB; ``0``: no limit): a file
    larger than that (a sparse 3 GiB "FMU") is refused from its size, before a byte is read.
    """
    path = Path(path)
    fd, st = _open_regular(path, what)
    return _stream(fd, st, path, what, _archive_limit() if max_bytes is None else max_bytes)


def copy_hashed(src: str | os.PathLike, dest: str | os.PathLike, what: str = "file", *,
                max_bytes: int | None = None) -> str:
    """Copy the regular file ``src`` to the new file ``dest`` and return the SHA-256 of the
    very bytes copied (one read: what is hashed is what ``dest`` holds).

    ``dest`` is created ``O_EXCL | O_NOFOLLOW``, mode 0600 (it must not exist; put it in a
    :func:`private_dir`). Removed again if the copy fails.
    """
    src, dest = Path(src), Path(dest)
    fd, st = _open_regular(src, what)
    try:
        out_fd = os.open(dest, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | _CLOEXEC, 0o600)
    except OSError:
        os.close(fd)
        raise
    try:
        with os.fdopen(out_fd, "wb") as out:
            return _stream(fd, st, src, what, _archive_limit() if max_bytes is None else max_bytes, out)
    except BaseException:
        dest.unlink(missing_ok=True)
        raise


def _trusted_owner(uid: int) -> bool:
    return uid in (0, os.geteuid())


def unsafe_location(path: str | os.PathLike) -> str | None:
    """Why another local user could replace ``path`` (a file we are about to load), or ``None``.

    Checked for the file, every folder above it, and the same for the path its symlinks
    lead to: each must be owned by root or by this user, and no folder may be writable by
    group or others unless it is sticky (``/tmp``: then others cannot rename or remove what
    is ours in it, and the next part is checked to be ours). The file must not be writable
    by group or others.
    """
    if os.name != "posix":
        return None
    p = Path(os.path.abspath(path))
    chains = [p]
    real = Path(os.path.realpath(p))
    if real != p:
        chains.append(real)
    for chain in chains:
        parts = [chain, *chain.parents]
        for i, part in enumerate(parts):
            try:
                st = os.lstat(part)
            except OSError as e:
                return f"{part}: {e.strerror or e}"
            if not _trusted_owner(st.st_uid):
                return f"{part} belongs to another user (uid {st.st_uid})"
            if stat.S_ISLNK(st.st_mode):
                continue                      # the link's folder is checked next; its target in ``real``
            writable = st.st_mode & 0o022
            if i == 0 and stat.S_ISREG(st.st_mode) and writable:
                return f"{part} can be written by other users (mode {stat.S_IMODE(st.st_mode):o})"
            if stat.S_ISDIR(st.st_mode) and writable and not st.st_mode & stat.S_ISVTX:
                return f"the folder {part} can be written by other users (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def private_dir(path: str | os.PathLike, what: str = "folder") -> Path:
    """The folder ``path``, made (mode 0700, parents as needed) if missing, checked if present:
    a real folder (not a symlink) owned by this user that neither group nor others can write
    (one they can only read, made by an older armcosim, is set to 0700).

    Raises :class:`FileRefused` when it exists and is not private (another user made it, or
    a umask of 000 did): then nothing armcosim writes or loads goes there.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError as e:
        raise FileRefused(f"{path}: cannot make the {what}: {e.strerror or e}") from None
    st = os.lstat(path)
    if not stat.S_ISDIR(st.st_mode):
        raise FileRefused(f"{path}: the {what} is {_kind(st.st_mode)}; expected a folder of this user's")
    if os.name == "posix":
        if st.st_uid != os.geteuid():
            raise FileRefused(f"{path}: the {what} belongs to another user (uid {st.st_uid}); refusing to use it")
        if st.st_mode & 0o022:
            raise FileRefused(f"{path}: the {what} is open to other users (mode {stat.S_IMODE(st.st_mode):o}): "
                              "anyone could have put files in it; refusing to use it (remove it, it is remade "
                              "with mode 0700)")
        if st.st_mode & 0o077:        # ours, and no one else could write: only readable by others
            os.chmod(path, 0o700)
    return path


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
