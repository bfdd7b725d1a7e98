"""Output folders and files that survive crashes, signals and a second writer.

Policy (the same for ``run``, ``plot`` and ``sweep``)
-----------------------------------------------------
An output folder belongs to one writer at a time and an existing result is kept:

* ``--out DIR`` is checked **before anything is simulated**: it must be a folder (or
  not exist yet: it is created), writable, and not in use.  A problem is one line
  naming the path and the reason (:class:`OutputError`, exit code 2).
* **A lock** (``DIR/.armcosim.lock``, :func:`fcntl.flock`) is held while a command
  writes into ``DIR``; a second writer is refused with the first one's pid and command
  line.  The kernel drops the lock when its process dies, even by ``SIGKILL``, so a
  lock never needs cleaning up, and "is a live process still writing this?" is
  answered by trying the lock (:func:`folder_in_use`).
* **An existing result is kept unless ``--overwrite``**: ``run`` refuses a folder that
  holds a ``run.json`` or ``results.csv``, ``plot`` one whose ``plots/`` holds PNGs,
  ``sweep`` a folder that holds a *different* sweep (the same sweep resumes: that is
  the sweep's merge rule, see :mod:`armcosim.sweep`).  ``--overwrite`` removes only the
  files armcosim writes (never other files in the folder) before writing anew.
* Files are written so that none is ever **half old, half new**: small files
  (``run.json``, ``sweep.json``, tables derived from a journal) are replaced
  atomically (:func:`atomic_write`: write a temporary file beside it, ``fsync``,
  ``rename``, ``fsync`` the folder); growing files (``results.csv``, the sweep journal)
  are created new (``O_EXCL``) and only appended to.
* Nothing is written **through a symlink** planted in the folder: temporary files are
  created with ``O_EXCL | O_NOFOLLOW`` and renamed over the target (a rename replaces a
  symlink, it does not follow it); appended files are opened with ``O_NOFOLLOW``.

Every ``OSError`` on a user's path becomes one line: :func:`path_problem`.
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import stat
import sys
import time
from collections.abc import Iterable
from pathlib import Path

from .errors import ArmCosimError

__all__ = ["LOCK_NAME", "DirLock", "OutputError", "atomic_write", "folder_in_use", "open_new_for_append",
           "path_problem", "prepare_output_dir", "check_free_space", "check_input_file", "remove_outputs"]

#: The lock file inside an output folder (kept after use: deleting it would race a new writer).
LOCK_NAME = ".armcosim.lock"

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


class OutputError(ArmCosimError, ValueError):
    """An output or input path cannot be used: one line naming the path and the reason.

    A ``ValueError`` (exit code 2: the command line names an unusable path), also when
    the problem is found while writing (e.g. the disk filled up), where ``during_run``
    is True and the command exits 1.
    """

    def __init__(self, path: str | os.PathLike, reason: str, *, during_run: bool = False):
        self.path = str(path)
        self.reason = reason
        self.during_run = during_run
        #: The partial result of a run that failed writing (set by the master), else None.
        self.result = None
        super().__init__(f"{self.path}: {reason}")


def os_reason(err: OSError) -> str:
    """An ``OSError``'s reason in words (no errno number, no Python repr)."""
    reasons = {errno.ENOSPC: "no space left on the device",
               errno.EDQUOT: "the disk quota is exceeded",
               errno.EFBIG: "the file would be larger than the file-size limit (ulimit -f)",
               errno.ENAMETOOLONG: "a name in the path is longer than the file system allows (255 bytes)",
               errno.ELOOP: "it is a symbolic link (not followed)",
               errno.EROFS: "the file system is read-only"}
    return reasons.get(err.errno) or err.strerror or str(err) or type(err).__name__


def path_problem(path: str | os.PathLike, action: str, err: OSError, *, during_run: bool = False) -> OutputError:
    """``OutputError("<path>: cannot <action>: <reason>")`` for an ``OSError``."""
    return OutputError(path, f"cannot {action}: {os_reason(err)}", during_run=during_run)


# --------------------------------------------------------------------------- writing


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY | _CLOEXEC)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def atomic_write(path: str | os.PathLike, data: str | bytes, *, durable: bool = True) -> Path:
    """Replace ``path`` with ``data`` atomically: a reader sees the old file or the new one.

    The data goes to ``.<name>.<pid>.tmp`` beside it (created with ``O_EXCL |
    O_NOFOLLOW``), is ``fsync``-ed (``durable``), then renamed over ``path``, and the
    folder is ``fsync``-ed.  A symlink at ``path`` is replaced, never followed.

    Raises
    ------
    OutputError
        One line naming the path and the reason (``OSError`` never escapes).
    """
    p = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
    try:
        if p.is_dir() and not p.is_symlink():
            raise OutputError(p, "cannot write the file: a folder of that name is in the way")
        try:
            os.unlink(tmp)              # left by a killed process whose pid we now have
        except FileNotFoundError:
            pass
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC, 0o644)
        try:
            _write_all(fd, raw)
            if durable:
                os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, p)
    except BaseException as e:              # an OSError, or a signal raised while writing
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError):
            raise path_problem(p, "write the file", e, during_run=True) from None
        raise
    if durable:
        _fsync_dir(p.parent)
    return p


def open_new_for_append(path: str | os.PathLike) -> int:
    """Create ``path`` (which must not exist) for appending; return the file descriptor.

    ``O_CREAT | O_EXCL | O_NOFOLLOW | O_APPEND``: never an old file's content under new
    rows, never through a symlink.
    """
    p = Path(path)
    try:
        return os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND | _NOFOLLOW | _CLOEXEC, 0o644)
    except OSError as e:
        raise path_problem(p, "create the file", e, during_run=True) from None


def open_existing_for_append(path: str | os.PathLike) -> int:
    """Open an existing regular file for appending (``O_NOFOLLOW``); the descriptor."""
    p = Path(path)
    try:
        fd = os.open(p, os.O_WRONLY | os.O_APPEND | _NOFOLLOW | _CLOEXEC)
    except OSError as e:
        raise path_problem(p, "open the file for appending", e) from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise OutputError(p, "is not a regular file")
    return fd


def append_bytes(fd: int, data: bytes, path: str | os.PathLike) -> None:
    """Append ``data`` with one ``write`` loop; an ``OSError`` becomes an :class:`OutputError`."""
    try:
        _write_all(fd, data)
    except OSError as e:
        raise path_problem(path, "append to the file", e, during_run=True) from None


# --------------------------------------------------------------------------- the lock


class DirLock:
    """An exclusive lock on an output folder (``DIR/.armcosim.lock``, ``flock``).

    ``acquire()`` raises :class:`OutputError` naming the holder when another process
    (or another writer in this process) has the folder.  Released by ``release()``, by
    closing, or by the kernel when the process ends in any way.
    """

    def __init__(self, directory: str | os.PathLike, *, what: str = "output folder"):
        self.directory = Path(directory)
        self.what = what
        self.fd: int | None = None

    @property
    def path(self) -> Path:
        return self.directory / LOCK_NAME

    def acquire(self) -> "DirLock":
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | _NOFOLLOW | _CLOEXEC, 0o644)
        except OSError as e:
            raise path_problem(self.directory, f"lock the {self.what} (creating {LOCK_NAME})", e) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            holder = _read_holder(fd)
            os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputError(self.directory, f"in use by another armcosim process ({holder}); wait for it "
                                                  f"to finish or choose another folder") from None
            raise path_problem(self.directory, f"lock the {self.what}", e) from None
        info = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.strftime("%Y-%m-%dT%H:%M:%S"),
                "argv": " ".join(sys.argv)[:300]}
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        except OSError:
            pass                        # the lock itself holds; the holder note is informative
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is not None:
            try:
                fcntl.flock(self.fd, fcntl.LOCK_UN)
            finally:
                os.close(self.fd)
                self.fd = None

    def __enter__(self) -> "DirLock":
        return self.acquire() if self.fd is None else self

    def __exit__(self, *exc) -> None:
        self.release()


def _read_holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode("utf-8", "replace") or "{}")
        return f"pid {info.get('pid', '?')}, since {info.get('since', '?')}: {info.get('argv', '?')}"
    except (OSError, ValueError):
        return "pid unknown"


def folder_in_use(directory: str | os.PathLike) -> bool:
    """True while a live process holds ``directory``'s lock (also one in this process)."""
    p = Path(directory) / LOCK_NAME
    try:
        fd = os.open(p, os.O_RDONLY | _NOFOLLOW | _CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


# --------------------------------------------------------------------------- folders


def prepare_output_dir(out: str | os.PathLike, *, existing: Iterable[str], overwrite: bool, what: str,
                       option: str = "--out", describe=None) -> DirLock:
    """Check, create and lock an output folder; apply the keep-unless-overwrite rule.

    Parameters
    ----------
    out : path-like
        The folder (created with its parents when missing).
    existing : iterable of str
        Names (relative to ``out``) whose presence means the folder holds a result.
    overwrite : bool
        Remove those (only those) instead of refusing.
    what : str
        What the folder is for ("run folder", "sweep folder"), for messages.
    describe : callable, optional
        ``describe(path) -> str``: a few words on the result found (e.g. its status).

    Returns
    -------
    DirLock
        Held; release it when the command has written everything.

    Raises
    ------
    OutputError
    """
    p = Path(out)
    if p.exists() and not p.is_dir():
        kind = "a file" if p.is_file() else "not a folder"
        raise OutputError(p, f"is {kind}; {option} expects a folder (it is created when missing)")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise path_problem(p, f"create the {what}", e) from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputError(p, f"cannot write into the {what}: permission denied")
    lock = DirLock(p, what=what).acquire()
    try:
        found = [n for n in existing if os.path.lexists(p / n)]
        if found and not overwrite:
            about = describe(p) if describe is not None else ""
            noun = what.removesuffix(" folder")          # "run", "sweep"; "plots" takes no article
            raise OutputError(p, f"already holds {noun if noun.endswith('s') else 'a ' + noun} ({', '.join(found)}"
                                 f"{'; ' + about if about else ''}); it is kept: give --overwrite "
                                 f"(Python: overwrite=True) to replace it, or choose another {option}")
        if found:
            remove_outputs(p, found)
    except BaseException:
        lock.release()
        raise
    return lock


def remove_outputs(directory: Path, names: Iterable[str]) -> None:
    """Remove armcosim's own outputs ``names`` from ``directory``, in the order given.

    A name ending in ``/*.png`` (``plots/*.png``) removes those files, then the folder if
    empty.  Symlinks are removed, never followed.  Other files are left alone.
    """
    for name in names:
        target = directory / name
        try:
            if target.is_symlink() or target.is_file():
                target.unlink()
            elif target.is_dir():
                for f in target.iterdir():
                    if (f.suffix == ".png" or f.name == LOCK_NAME) and (f.is_symlink() or f.is_file()):
                        f.unlink()
                try:
                    target.rmdir()
                except OSError:
                    pass            # other files of the user's: the folder stays
        except FileNotFoundError:
            pass
        except OSError as e:
            raise path_problem(target, "remove the old output (--overwrite)", e) from None
    _fsync_dir(directory)


def check_free_space(directory: str | os.PathLike, need_bytes: float, *, what: str) -> None:
    """Refuse (one line with the numbers) when ``need_bytes`` will not fit on the device."""
    try:
        st = os.statvfs(directory)
    except OSError:
        return
    free = st.f_bavail * st.f_frsize
    if need_bytes > free:
        raise OutputError(directory, f"{what} needs about {_size(need_bytes)} but the device has {_size(free)} free")


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # pragma: no cover


def human_size(n: float) -> str:
    """``1536 -> '1.5 KiB'``."""
    return _size(n)


# --------------------------------------------------------------------------- reading a user's file


def check_input_file(path: str | os.PathLike, *, what: str, suffixes: Iterable[str] = ()) -> Path:
    """A user's input file: exists, is a regular file (no folder, device, FIFO), readable.

    Raises
    ------
    OutputError
        ``"<path>: <reason>"`` (one line).
    """
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise OutputError(p, f"no such file (expected {what})") from None
    except OSError as e:
        raise path_problem(p, f"read {what}", e) from None
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(p, f"is a folder; expected {what}")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(p, f"is not a regular file (a device or FIFO?); expected {what}")
    if not os.access(p, os.R_OK):
        raise OutputError(p, f"cannot read {what}: permission denied")
    sfx = tuple(suffixes)
    if sfx and p.suffix.lower() not in sfx:
        raise OutputError(p, f"expected {what} ({'/'.join(sfx)}), got a '{p.suffix or 'no suffix'}' file")
    return p


def save_png(fig, path: str | os.PathLike) -> Path:
    """Save a matplotlib figure as a PNG, atomically (never a half-written or symlink-followed file)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return atomic_write(path, buf.getvalue(), durable=False)
