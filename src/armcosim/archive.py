"""Reading untrusted zip archives (FMUs and SSPs), and writing deterministic ones.

Every FMU and SSP armcosim opens may come from someone else, and nothing in it is trusted
before the user runs the FMU's binary. This module is the one place that reads them:

- entry names are normalised (``./`` and repeated ``/`` dropped) and the whole archive is
  refused when one is absolute, has a ``..`` part, a drive letter, a backslash or a NUL,
  is nested more than :data:`MAX_DEPTH` folders deep or longer than :data:`MAX_NAME`, or
  when two names normalise to the same path (unless both are folders or hold the same
  bytes: the Reference FMUs store ``extra/`` twice);
- files are written only below the extraction folder, which armcosim creates itself
  (``mkdtemp``, mode 0700), into sub-folders it created, each file opened with
  ``O_CREAT | O_EXCL | O_NOFOLLOW`` and its resolved path checked to be inside the folder
  (so neither a planted symlink nor a name trick can redirect a write);
- a cap on the total uncompressed size and on the number of entries of one archive
  (checked against the central directory before anything is written, and again while
  inflating, so a lying header cannot get past it either), and a cap on any text entry
  read into memory (``modelDescription.xml``, ``SystemStructure.ssd``, ``.ssv``);
- every extraction folder is removed on every way out of the process: errors, normal
  exit, ``SIGTERM``/``SIGHUP``/``SIGINT`` (see :func:`install_signal_cleanup`). Only
  ``SIGKILL`` (which no process can catch) leaves one behind.

Limits (defaults generous for real FMUs; each settable by an environment variable, which
also reaches dask workers started on this machine, or for the process with
:func:`set_limits`)::

    ARMCOSIM_MAX_ARCHIVE_BYTES    total uncompressed size of one archive   1 GiB
    ARMCOSIM_MAX_ARCHIVE_ENTRIES  entries in one archive                    20000
    ARMCOSIM_MAX_TEXT_BYTES       one XML/SSV/scenario/run.json file        128 MiB
    ARMCOSIM_MAX_XML_ELEMENTS     XML elements of one modelDescription.xml  1000000
                                  (of one SSP: its SSD and SSVs together)

Values are integers with an optional ``K``, ``M`` or ``G`` suffix (powers of 1024).

Writing: :func:`zip_bytes` is the one deterministic archive writer (sorted entries, fixed
timestamps and permissions), used for SSP export and by ``tools/fmubuild`` for every FMU.
"""
from __future__ import annotations

import atexit
import io
import os
import re
import shutil
import signal
import stat
import tempfile
import threading
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

from .errors import ArmCosimError

__all__ = ["ArchiveError", "Limits", "SafeArchive", "extract_fmu", "get_limits", "install_signal_cleanup",
           "make_extraction_dir", "open_archive", "remove_extraction_dir", "set_limits", "zip_bytes"]

#: The timestamp of every entry :func:`zip_bytes` writes (the earliest a zip file can hold).
FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def zip_bytes(entries: Mapping[str, bytes]) -> bytes:
    """A deflated zip archive of ``entries`` (archive name -> bytes), deterministic.

    Parameters
    ----------
    entries : mapping of str to bytes
        The files of the archive by their names in it.

    Returns
    -------
    bytes
        The archive: entries sorted by name, every timestamp :data:`FIXED_ZIP_TIME`, shared
        libraries (``*.so``) mode 0755 and everything else 0644, so the same entries always
        give the same bytes (a changed archive is a changed input, never a changed clock).
        Callers write it in one piece (``outputs.atomic_write`` or ``Path.write_bytes``).
    """
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            z.writestr(info, entries[name])
    return buf.getvalue()

_CHUNK = 1 << 20

#: The deepest entry (folders) and the longest entry name an archive may hold. Real FMUs
#: nest a few folders (``binaries/linux64/x.so``, a bundled package ``resources/...``); an
#: entry 2100 folders deep made the extraction folder impossible to remove (issue 26).
MAX_DEPTH = 64
MAX_NAME = 1024


class ArchiveError(ArmCosimError, ValueError):
    """An archive (FMU, SSP) is refused: unsafe entry name, too large, too many entries, unreadable."""


@dataclass(frozen=True)
class Limits:
    """Caps on what one archive may make armcosim write or read (bytes, entries)."""

    max_bytes: int = 1 << 30
    max_entries: int = 20_000
    max_text_bytes: int = 128 << 20
    max_elements: int = 1_000_000


_ENV = {"max_bytes": "ARMCOSIM_MAX_ARCHIVE_BYTES", "max_entries": "ARMCOSIM_MAX_ARCHIVE_ENTRIES",
        "max_text_bytes": "ARMCOSIM_MAX_TEXT_BYTES", "max_elements": "ARMCOSIM_MAX_XML_ELEMENTS"}
_SET: dict[str, int] = {}
_SUFFIX = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


def _parse_size(text: str, var: str) -> int:
    m = re.fullmatch(r"\s*(\d+)\s*([KMGT]?)(?:i?B)?\s*", text, re.IGNORECASE)
    if not m:
        raise ArchiveError(f"${var} = {text!r}: expected a whole number with an optional K, M or G suffix")
    return int(m.group(1)) * _SUFFIX[m.group(2).upper()]


def get_limits() -> Limits:
    """The limits in force: :func:`set_limits` values, else the environment, else the defaults."""
    values = {}
    for field, var in _ENV.items():
        if field in _SET:
            values[field] = _SET[field]
        elif os.environ.get(var, "").strip():
            values[field] = _parse_size(os.environ[var], var)
    return replace(Limits(), **values)


def set_limits(**limits: int | None) -> None:
    """Set limits for this process (``max_bytes=…, max_entries=…, max_text_bytes=…``; ``None`` unsets)."""
    for field, value in limits.items():
        if field not in _ENV:
            raise TypeError(f"unknown limit {field!r}; expected one of {', '.join(_ENV)}")
        if value is None:
            _SET.pop(field, None)
        else:
            _SET[field] = int(value)


def _size(n: int) -> str:
    for unit, k in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= k:
            return f"{n / k:.3g} {unit} ({n} bytes)"
    return f"{n} bytes"


# ------------------------------------------------------------------------------- names

_DRIVE = re.compile(r"^[A-Za-z]:")


def safe_name(name: str) -> str | None:
    """The normalised form of an archive entry name, or ``None`` when it is unsafe.

    Unsafe: empty, absolute (``/x``), a drive letter (``C:``), a backslash, a NUL, or a
    ``..`` part. Normalised: ``./`` parts and repeated or trailing ``/`` dropped.
    """
    if not name or "\\" in name or "\0" in name or name.startswith("/") or _DRIVE.match(name):
        return None
    parts = [p for p in name.split("/") if p not in ("", ".")]
    if not parts or ".." in parts:
        return None
    return "/".join(parts)


def _why_unsafe(name: str) -> str:
    if not name:
        return "an empty name"
    if "\\" in name:
        return "a backslash in the name"
    if "\0" in name:
        return "a NUL in the name"
    if name.startswith("/"):
        return "an absolute path"
    if _DRIVE.match(name):
        return "a drive letter"
    if ".." in name.split("/"):
        return "a '..' part"
    return "no file name"


# ----------------------------------------------------------------------------- reading


def check_regular_file(path: Path, what: str = "file") -> os.stat_result:
    """``os.stat`` of ``path`` (following symlinks), :class:`ArchiveError` unless it is a regular file."""
    try:
        st = os.stat(path)
    except OSError as e:
        raise ArchiveError(f"{path}: cannot read the {what}: {e.strerror or e}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ArchiveError(f"{path}: the {what} is not a regular file ({_kind(st.st_mode)}); "
                           "expected a regular file")
    return st


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def _same_entry(zf: zipfile.ZipFile, a: zipfile.ZipInfo, b: zipfile.ZipInfo) -> bool:
    """Whether two entries of one name are the same: both folders, or files with the same bytes.

    Compared chunk by chunk, at most the stated size of each (the archive's size cap counts it).
    """
    if a.is_dir() or b.is_dir():
        return a.is_dir() and b.is_dir()
    if a.file_size != b.file_size or a.CRC != b.CRC:
        return False
    try:
        with zf.open(a) as fa, zf.open(b) as fb:
            while True:
                x, y = fa.read(_CHUNK), fb.read(_CHUNK)
                if x != y:
                    return False
                if not x:
                    return True
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError, OSError):
        return False


class SafeArchive:
    """A zip archive whose entry names, entry count and total size have been checked.

    Use :func:`open_archive`. ``names`` maps each normalised file name (folders left out)
    to its :class:`zipfile.ZipInfo`.
    """

    def __init__(self, path: Path, zf: zipfile.ZipFile, limits: Limits, what: str):
        self.path = path
        self.zf = zf
        self.limits = limits
        self.what = what
        self.names: dict[str, zipfile.ZipInfo] = {}
        infos = zf.infolist()
        if len(infos) > limits.max_entries:
            raise ArchiveError(f"{path}: the {what} has {len(infos)} entries, more than the limit of "
                               f"{limits.max_entries} (set ARMCOSIM_MAX_ARCHIVE_ENTRIES to allow more)")
        total = 0
        seen: dict[str, zipfile.ZipInfo] = {}
        for info in infos:
            norm = safe_name(info.filename)
            if norm is None:
                raise ArchiveError(f"{path}: the {what} has an unsafe entry name {info.filename!r} "
                                   f"({_why_unsafe(info.filename)}); refusing the whole archive")
            if norm.count("/") >= MAX_DEPTH or len(norm) > MAX_NAME:
                raise ArchiveError(f"{path}: the {what} has an entry nested {norm.count('/') + 1} folders deep "
                                   f"({len(norm)} characters, {norm[:40]!r}...), more than the limit of "
                                   f"{MAX_DEPTH} folders and {MAX_NAME} characters; refusing the whole archive")
            if norm in seen:
                first = seen[norm]
                total += info.file_size       # comparing inflates it: within the cap first
                if total > limits.max_bytes:
                    raise ArchiveError(self._too_big(total))
                if _same_entry(zf, first, info):     # the Reference FMUs store extra/ twice, byte for byte
                    continue
                spelt = "" if first.filename == info.filename else \
                    f" (spelt {first.filename!r} and {info.filename!r})"
                raise ArchiveError(f"{path}: the {what} has two different entries for {norm!r}{spelt}; "
                                   "refusing the whole archive")
            seen[norm] = info
            if info.is_dir():
                continue
            total += info.file_size
            self.names[norm] = info
        for norm in self.names:      # a file that is also a folder of another entry
            parent = norm.rsplit("/", 1)[0] if "/" in norm else None
            while parent:
                if parent in self.names:
                    raise ArchiveError(f"{path}: the {what} has {parent!r} both as a file and as a folder "
                                       f"of {norm!r}; refusing the whole archive")
                parent = parent.rsplit("/", 1)[0] if "/" in parent else None
        self.total = total
        if total > limits.max_bytes:
            raise ArchiveError(self._too_big(total))

    def _too_big(self, total: int, *, written: bool = False) -> str:
        cap = _size(self.limits.max_bytes)
        if written:      # the headers said less than what inflating gives
            return (f"{self.path}: the {self.what} inflates to more than the limit of {cap} (its headers "
                    "understate the sizes); refused (set ARMCOSIM_MAX_ARCHIVE_BYTES to allow more)")
        return (f"{self.path}: the {self.what} would inflate to {_size(total)}, more than the limit of {cap}; "
                "refused (set ARMCOSIM_MAX_ARCHIVE_BYTES to allow more)")

    def __enter__(self) -> "SafeArchive":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.zf.close()

    def __contains__(self, name: str) -> bool:
        return name in self.names

    def _stream(self, name: str, limit: int, too_big):
        """Chunks of entry ``name``, stopping with ``too_big(n)`` once more than ``limit`` bytes come out."""
        info = self.names[name]
        n = 0
        try:
            with self.zf.open(info) as src:
                while True:
                    chunk = src.read(_CHUNK)
                    if not chunk:
                        return
                    n += len(chunk)
                    if n > limit:
                        raise ArchiveError(too_big(n))
                    yield chunk
        except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, EOFError, OSError) as e:
            raise ArchiveError(f"{self.path}: entry {name!r} of the {self.what} cannot be read: {e}") from None

    def text_chunks(self, name: str):
        """The bytes of a text entry in chunks (at most ``max_text_bytes`` in all), never whole in memory."""
        limit = self.limits.max_text_bytes
        return self._stream(name, limit, lambda n: f"{self.path}: {name} in the {self.what} is larger than the "
                                                   f"limit of {_size(limit)} for a text file; refused (set "
                                                   "ARMCOSIM_MAX_TEXT_BYTES to allow more)")

    def read_text(self, name: str) -> bytes:
        """The bytes of a text entry (XML, SSV), at most ``max_text_bytes``."""
        if name not in self.names:
            raise KeyError(name)
        limit = self.limits.max_text_bytes

        def too_big(n):
            return (f"{self.path}: {name} in the {self.what} is larger than the limit of {_size(limit)} for a "
                    "text file; refused (set ARMCOSIM_MAX_TEXT_BYTES to allow more)")
        if self.names[name].file_size > limit:
            raise ArchiveError(too_big(self.names[name].file_size))
        return b"".join(self._stream(name, limit, too_big))

    def extract(self, dest: Path, names=None) -> Path:
        """Write ``names`` (default: every file) below the folder ``dest``.

        ``dest`` must be an empty folder this process created (see :func:`make_extraction_dir`).
        Files are created with ``O_EXCL | O_NOFOLLOW`` in folders created here, each
        resolved path checked to lie inside ``dest``; at most ``max_bytes`` in all are written.
        """
        dest = Path(dest)
        root = dest.resolve()
        made: set[Path] = {root}
        budget = self.limits.max_bytes
        written = 0
        for name in (self.names if names is None else names):
            if name not in self.names:
                raise KeyError(name)
            target = root.joinpath(*name.split("/"))
            folder = target.parent
            missing = []
            p = folder
            while p not in made:
                missing.append(p)
                p = p.parent
                if p == p.parent:     # cannot happen for a safe name; refuse rather than walk out
                    raise ArchiveError(f"{self.path}: entry {name!r} would be written outside {dest}")
            for p in reversed(missing):
                os.mkdir(p, 0o700)
                made.add(p)
            if os.path.realpath(folder) != str(folder) or not str(target).startswith(str(root) + os.sep):
                raise ArchiveError(f"{self.path}: entry {name!r} would be written outside {dest}")
            info = self.names[name]
            mode = 0o700 if (info.external_attr >> 16) & 0o111 else 0o600
            flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)
            fd = os.open(target, flags, mode)
            with os.fdopen(fd, "wb") as out:
                for chunk in self._stream(name, budget - written,
                                          lambda n: self._too_big(written + n, written=True)):
                    out.write(chunk)
                written += out.tell()
        return dest


def open_archive(path: str | os.PathLike, *, what: str = "archive", limits: Limits | None = None) -> SafeArchive:
    """Open and check a zip archive (:class:`SafeArchive`); :class:`ArchiveError` if refused."""
    path = Path(path)
    check_regular_file(path, what)
    try:
        zf = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError) as e:
        raise ArchiveError(f"{path}: the {what} is not a readable zip archive: {e}") from None
    try:
        return SafeArchive(path, zf, limits or get_limits(), what)
    except BaseException:
        zf.close()
        raise


# ------------------------------------------------------------------- extraction folders

_DIRS: set[str] = set()
_DIRS_LOCK = threading.Lock()
_PID = os.getpid()


def _cleanup() -> None:
    if os.getpid() != _PID:        # a forked child must not remove its parent's folders
        return
    with _DIRS_LOCK:
        dirs = list(_DIRS)
        _DIRS.clear()
    for d in dirs:
        shutil.rmtree(d, ignore_errors=True)


atexit.register(_cleanup)


def make_extraction_dir(prefix: str = "armcosim-") -> Path:
    """A new private folder (mode 0700) under the temp folder, removed when the process ends."""
    d = tempfile.mkdtemp(prefix=prefix)
    with _DIRS_LOCK:
        _DIRS.add(d)
    install_signal_cleanup()
    return Path(d)


def remove_extraction_dir(path: str | os.PathLike) -> None:
    """Remove an extraction folder now (and forget it)."""
    with _DIRS_LOCK:
        _DIRS.discard(str(path))
    shutil.rmtree(path, ignore_errors=True)


def extract_fmu(fmu_path: str | os.PathLike, dest: Path | None = None, *, limits: Limits | None = None,
                name: str | os.PathLike | None = None) -> Path:
    """Extract an FMU into ``dest`` (default: a new :func:`make_extraction_dir`).

    ``dest`` is created (it must not exist yet); on any failure it is removed again.
    ``name``: the FMU as the user knows it, for messages (default ``fmu_path``).
    """
    from .outputs import os_reason

    shown = fmu_path if name is None else name
    fresh = dest is None
    try:
        if fresh:
            dest = make_extraction_dir("armcosim-fmu-")
        else:
            dest = Path(dest)
            os.mkdir(dest, 0o700)
    except OSError as e:
        raise ArchiveError(f"{shown}: cannot extract the FMU: cannot create a folder in the temporary folder "
                           f"{tempfile.gettempdir()}: {os_reason(e)} (set TMPDIR to another folder)") from None
    try:
        with open_archive(fmu_path, what="FMU", limits=limits) as a:
            a.extract(dest)
    except BaseException as e:
        if fresh:
            remove_extraction_dir(dest)
        else:
            shutil.rmtree(dest, ignore_errors=True)
        if isinstance(e, OSError):
            raise ArchiveError(f"{shown}: cannot extract the FMU into the temporary folder {dest.parent}: "
                               f"{os_reason(e)} (free some space or set TMPDIR to another folder)") from None
        raise
    return dest


_SIGNALS_INSTALLED = False


def _on_signal(signum, frame):
    # turn the signal into an exception, so ``finally`` blocks, context managers and
    # ``atexit`` run (the default action would end the process on the spot)
    signal.signal(signum, signal.SIG_DFL)       # a second signal ends it the hard way
    raise SystemExit(128 + signum)


def install_signal_cleanup() -> None:
    """End the process through ``SystemExit`` on SIGTERM and SIGHUP (main thread, default handlers only)."""
    global _SIGNALS_INSTALLED
    if _SIGNALS_INSTALLED or threading.current_thread() is not threading.main_thread():
        return
    _SIGNALS_INSTALLED = True
    for name in ("SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is not None and signal.getsignal(sig) == signal.SIG_DFL:
            signal.signal(sig, _on_signal)


def check_fmu(fmu_path: str | os.PathLike, *, limits: Limits | None = None) -> list[str]:
    """Check an FMU before any other reader (fmpy) opens it; its file names, for the caller.

    Refuses (:class:`ArchiveError`) unsafe names, too many entries, too large a total and a
    ``modelDescription.xml`` over ``max_text_bytes`` (which fmpy would read whole into memory).
    """
    with open_archive(fmu_path, what="FMU", limits=limits) as a:
        md = a.names.get("modelDescription.xml")
        if md is not None and md.file_size > a.limits.max_text_bytes:
            raise ArchiveError(f"{a.path}: modelDescription.xml in the FMU is {_size(md.file_size)}, more than the "
                               f"limit of {_size(a.limits.max_text_bytes)} for a text file; refused "
                               "(set ARMCOSIM_MAX_TEXT_BYTES to allow more)")
        if md is not None:
            count_elements(a.text_chunks("modelDescription.xml"),
                           a.limits.max_elements, f"{a.path}: modelDescription.xml in the FMU")
        return list(a.names)


def element_count(data: bytes) -> int:
    """The number of elements an XML text can hold, counted in C speed: every ``<`` that
    does not open an end tag, a comment, a declaration or a processing instruction (an upper
    bound: a ``<`` in a CDATA section counts too)."""
    return data.count(b"<") - data.count(b"</") - data.count(b"<!") - data.count(b"<?")


def count_elements(chunks, limit: int, where: str, *, already: int = 0) -> int:
    """:func:`element_count` of a document given as byte chunks, plus ``already``;
    :class:`ArchiveError` as soon as it passes ``limit``.

    A few kilobytes of deflated XML can hold millions of elements, and a tree of them (lxml,
    ElementTree, then fmpy's objects) takes about a kilobyte each: the count is checked
    before anything builds one."""
    n = already
    for chunk in chunks:
        n += element_count(chunk)
        if n > limit:
            raise ArchiveError(f"{where} has more than {limit} XML elements; refused "
                               "(set ARMCOSIM_MAX_XML_ELEMENTS to allow more)")
    return n
