"""Simulation results: one structured array plus metadata, saved as ``results.csv`` + ``run.json``.

``results.csv`` is written as :func:`fmpy.util.write_csv` writes (first column ``time``,
then ``instance.variable`` columns, numbers only), so :func:`fmpy.util.read_csv` and
fmpy's plotting read it unchanged.  String columns go to ``strings.csv`` beside it
(``time`` and the Strings, each value encoded losslessly: :func:`encode_string_cell`);
:func:`load` joins the two.  ``run.json`` holds the metadata: the scenario's path
and hash, overrides, each component's FMU path, GUID and hash, versions,
algorithm and time grid, wall time and time per component, events applied,
``partial`` and the error message, and the column list.
"""
from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SimulationResult", "compare", "load", "vector_columns"]


@dataclass
class SimulationResult:
    """The recorded trajectories of one run.

    Attributes
    ----------
    data : numpy.ndarray
        Structured array, field ``time`` (s) first, then ``"instance.variable"``
        fields (float64; integers and booleans as exact floats).
    metadata : dict
        What ``run.json`` holds (see module docstring).
    partial : bool
        True when the run stopped early (error, non-finite value, interrupt); the
        rows are those recorded up to that point.
    error : str or None
        The error message of a partial run.
    """

    data: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)
    partial: bool = False
    error: str | None = None

    @classmethod
    def from_recording(cls, rec: np.ndarray, names: Sequence[str], index: Sequence[int], *, partial: bool,
                       metadata: dict, error: str | None,
                       strings: tuple[Sequence[str], Sequence[Sequence[str]]] = ((), ())) -> "SimulationResult":
        """Build from the master's float recording (column 0 = time, ``index`` picks the others);
        ``strings``: names of String columns and their rows (recorded as Python ``str`` objects)."""
        snames, srows = strings
        dtype = np.dtype([("time", np.float64)] + [(n, np.float64) for n in names] + [(n, object) for n in snames])
        data = np.empty(len(rec), dtype=dtype)
        data["time"] = rec[:, 0]
        for n, j in zip(names, index):
            data[n] = rec[:, j]
        for j, n in enumerate(snames):
            col = [r[j] for r in srows[:len(rec)]]
            data[n] = col + [""] * (len(rec) - len(col))
        return cls(data=data, metadata=metadata, partial=partial, error=error)

    @property
    def columns(self) -> list[str]:
        """Field names (``time`` first)."""
        return list(self.data.dtype.names)

    @property
    def time(self) -> np.ndarray:
        return self.data["time"]

    def final(self, name: str) -> float:
        """The last recorded value of a column."""
        return float(self.data[name][-1])

    def __getitem__(self, name: str) -> np.ndarray:
        """``result["plant.phi[1]"]``: one column; ``result["plant.phi"]``: the vector's
        columns ``phi[1] .. phi[k]`` as an ``(n, k)`` array (see :meth:`vector`)."""
        names = self.data.dtype.names or ()
        if name in names:
            return self.data[name]
        cols = vector_columns(names, name)
        if cols:
            return self.vector(name)
        raise KeyError(f"{name!r} is not a recorded column or vector{suggest_column(name, names)}")

    def __contains__(self, name: object) -> bool:
        names = self.data.dtype.names or ()
        return isinstance(name, str) and (name in names or bool(vector_columns(names, name)))

    def vector(self, name: str) -> np.ndarray:
        """The columns ``name[1] .. name[k]`` as an ``(n, k)`` float array (element order)."""
        cols = vector_columns(self.data.dtype.names or (), name)
        if not cols:
            raise KeyError(f"{name!r} has no recorded elements {name}[1], {name}[2], ..."
                           f"{suggest_column(name, self.data.dtype.names or ())}")
        return np.column_stack([self.data[c] for c in cols])

    def expand(self, names: Sequence[str]) -> list[str]:
        """Column names for ``names``, a vector's base name standing for its elements (in
        order); ``KeyError`` naming the first unknown one."""
        out: list[str] = []
        cols = self.data.dtype.names or ()
        for n in names:
            if n in cols:
                out.append(n)
            elif vector_columns(cols, n):
                out += vector_columns(cols, n)
            else:
                raise KeyError(f"{n!r} is not a recorded column or vector{suggest_column(n, cols)}")
        return out

    @property
    def units(self) -> dict[str, str]:
        """Unit of each column (``""`` where the FMU declares none; ``time``: ``"s"``),
        from the modelDescriptions (recorded in ``run.json`` as ``units``)."""
        recorded = self.metadata.get("units") or {}
        return {c: ("s" if c == "time" else str(recorded.get(c) or "")) for c in self.columns}

    def unit(self, name: str) -> str:
        """Unit of a column or of a vector's elements (``""`` if none is declared)."""
        units = self.units
        if name in units:
            return units[name]
        cols = vector_columns(self.columns, name)
        if not cols:
            raise KeyError(f"{name!r} is not a recorded column or vector{suggest_column(name, self.columns)}")
        return units[cols[0]]

    @property
    def overrides(self) -> dict[str, Any]:
        """The overrides of the run (``set``, ``stop`` ...), as recorded."""
        return dict(self.metadata.get("overrides") or {})

    @property
    def label(self) -> str:
        """A short name for legends: the scenario's stem and its parameter overrides."""
        stem = Path(str((self.metadata.get("scenario") or {}).get("path") or "run")).stem
        sets = self.overrides.get("set") or {}
        extra = [f"{k}={_short_value(v)}" for k, v in sets.items()]
        for key in ("stop", "step", "algorithm"):
            if key in self.overrides:
                extra.append(f"{key}={_short_value(self.overrides[key])}")
        return stem + (f" ({', '.join(extra)})" if extra else "")

    def __repr__(self) -> str:
        n = len(self.data)
        span = f"t = {self.time[0]:.6g} .. {self.time[-1]:.6g} s" if n else "no rows"
        more = f", error={self.error!r}" if self.error else ""
        return (f"<SimulationResult {self.label!r}: {self.status}, {n} rows, {len(self.columns) - 1} columns, "
                f"{span}{more}>")

    def to_pandas(self, columns: Sequence[str] | None = None):
        """A :class:`pandas.DataFrame` indexed by ``time`` (s), one column per recorded
        variable (``columns``: a subset, vector base names expand); the units are in
        ``df.attrs["units"]``.  Needs the optional extra ``pandas``."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("SimulationResult.to_pandas needs pandas: pip install 'armcosim[pandas]'") from None
        cols = [c for c in self.columns[1:]] if columns is None else self.expand(columns)
        df = pd.DataFrame({c: self.data[c] for c in cols}, index=pd.Index(self.time, name="time"))
        units = self.units
        df.attrs["units"] = {c: units[c] for c in ["time", *cols]}
        df.attrs["label"] = self.label
        return df

    @property
    def status(self) -> str:
        """``ok``, ``failed``, ``interrupted``, ``stopped by the FMU``, or ``running`` for a
        run that never finished (see :func:`load`)."""
        return str(self.metadata.get("status") or ("ok" if not self.partial else "failed"))

    @property
    def state(self) -> str:
        """A word on a result: ``never finished``, ``cut short`` (it finished, but its files
        hold fewer rows than it recorded), or its :attr:`status`."""
        if self.never_finished:
            return "never finished"
        if self.partial and self.status in ("ok", "terminated"):
            return "cut short"
        return self.status

    @property
    def never_finished(self) -> bool:
        """True for a folder whose ``run.json`` still says ``running`` (killed or crashed)."""
        return self.metadata.get("status") == "running"

    def save(self, directory: str | os.PathLike, *, overwrite: bool = True) -> Path:
        """Write ``results.csv`` and ``run.json`` into ``directory`` (created); return it.

        The folder is locked while writing; ``run.json`` is removed first and written
        last (atomically), so the folder never pairs an old ``run.json`` with new rows.
        With ``overwrite=False`` a folder that holds a run is refused
        (:class:`~armcosim.outputs.OutputError`).
        """
        from .outputs import prepare_output_dir

        d = Path(directory)
        lock = prepare_output_dir(d, existing=RUN_FILES, overwrite=overwrite, what="run folder",
                                  describe=describe_run_folder)
        try:
            w = ResultsWriter(d)
            w.start(self.columns, self.metadata,
                    string_columns=[n for n in self.columns if self.data.dtype[n] == object])
            w.finish(self)
        finally:
            lock.release()
        return d


def vector_columns(columns: Sequence[str], name: str) -> list[str]:
    """The columns ``name[1]``, ``name[2]`` ... present in ``columns``, in element order.

    Parameters
    ----------
    columns : sequence of str
        Column names (``"instance.variable"``).
    name : str
        A vector's base name (``"controller.p_hat"``).

    Returns
    -------
    list of str
        Ordered by element index (``p_hat[2]`` before ``p_hat[10]``); empty if ``name`` is
        not a vector in ``columns``.
    """
    prefix = name + "["
    found = []
    for c in columns:
        if c.startswith(prefix) and c.endswith("]"):
            idx = c[len(prefix):-1]
            if idx.isdigit():
                found.append((int(idx), c))
    return [c for _, c in sorted(found)]


def suggest_column(name: str, columns: Sequence[str]) -> str:
    import difflib

    bases = sorted({c.split("[", 1)[0] for c in columns})
    variable = name.split(".", 1)[-1]
    elsewhere = [c for c in bases + list(columns) if c.split(".", 1)[-1] == variable]   # same name, other instance
    match = elsewhere or difflib.get_close_matches(name, bases + list(columns), n=1, cutoff=0.6)
    return f" (did you mean {match[0]!r}?)" if match else ""


def _short_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_short_value(x) for x in v) + "]"
    return str(v)


def compare(a: "SimulationResult", b: "SimulationResult", names: Sequence[str] | None = None) -> dict[str, dict]:
    """Per column: the largest absolute difference and where, for the columns both results share.

    Parameters
    ----------
    a, b : SimulationResult
        Two runs on the same time grid.
    names : sequence of str, optional
        Compare only these columns (vector base names expand); default: every shared column.

    Returns
    -------
    dict
        ``{column: {"max_abs": float, "t": float, "rms": float}}``; ``max_abs == 0`` for
        every column means the runs are bit-identical on those columns.

    Raises
    ------
    ValueError
        The time grids differ (interpolating would hide a grid difference).
    """
    from ._args import need_names, need_result

    need_result("compare", "a", a, of=SimulationResult)
    need_result("compare", "b", b, of=SimulationResult)
    need_names("compare", "names", names)
    if len(a.data) != len(b.data) or not np.array_equal(a.time, b.time):
        raise ValueError(f"the runs have different time grids ({len(a.data)} and {len(b.data)} rows, "
                         f"t_end {a.time[-1] if len(a.data) else None} and {b.time[-1] if len(b.data) else None}); "
                         "compare needs equal grids")
    common = [c for c in a.columns[1:] if c in (b.data.dtype.names or ())]
    cols = common if names is None else [c for c in a.expand(names) if c in common]
    out = {}
    for c in cols:
        d = np.abs(a.data[c] - b.data[c])
        k = int(np.nanargmax(d)) if len(d) and not np.all(np.isnan(d)) else 0
        out[c] = {"max_abs": float(d[k]) if len(d) else 0.0, "t": float(a.time[k]) if len(d) else 0.0,
                  "rms": float(np.sqrt(np.nanmean(d ** 2))) if len(d) else 0.0}
    return out


#: What a run folder holds, in the order ``--overwrite`` removes them (``run.json``
#: first: without it the folder reads as "not a finished run", never as a mix).
RUN_FILES = ("run.json", "results.csv", "strings.csv", "results.mat", "plots")

#: Rows are appended to ``results.csv`` at least this often while a run steps (s) ...
FLUSH_SECONDS = 1.0
#: ... or when this many rows are waiting.
FLUSH_ROWS = 20000


def _mat_name(name: str, taken: set) -> str:
    """A MATLAB identifier for ``name`` (letters, digits, ``_``; a letter first; at most 63
    characters), unique among ``taken``."""
    import re

    ident = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not ident[:1].isalpha():
        ident = "x" + ident
    ident = ident[:63]
    out, k = ident, 2
    while out in taken:
        out = f"{ident[:60]}_{k}"
        k += 1
    taken.add(out)
    return out


def mat_signals(result: "SimulationResult") -> dict:
    """The numeric columns of ``result`` as nested dicts, one per component and signal, for
    :func:`scipy.io.savemat` (which writes them as MATLAB structs):
    ``{instance: {variable: {"time", "values", "unit", "name", "columns"}}}``.

    A vector's elements (``phi[1]``, ``phi[2]``) are one signal, its ``values`` an n x k matrix
    (column j = element j, as ``result["plant.phi"]``); ``name`` is the armcosim name
    (``plant.phi``), ``columns`` its columns' names; ``unit`` is one char array, or a 1 x k cell
    array (one per column) where the elements differ (``controller.p_hat``: kg, ..., kg.m2); names
    that are not MATLAB identifiers are made ones (``a-b`` -> ``a_b``), the original kept in ``name``.
    """
    groups: dict[str, dict[str, list[str]]] = {}
    for c in result.columns[1:]:
        if result.data.dtype[c].kind != "f":
            continue
        inst, _, var = c.partition(".")
        groups.setdefault(inst, {}).setdefault(var.split("[", 1)[0], []).append(c)
    units = result.units
    t = np.asarray(result.data["time"], dtype=float).reshape(-1, 1)
    out: dict = {}
    top: set = set()
    for inst, variables in groups.items():
        comp: dict = {}
        taken: set = set()
        for base, cols in variables.items():
            values = (np.column_stack([result.data[c] for c in cols]) if len(result.data)
                      else np.zeros((0, len(cols))))
            col_units = [units.get(c, "") for c in cols]
            comp[_mat_name(base, taken)] = {
                "time": t, "values": values,
                "unit": col_units[0] if len(set(col_units)) == 1 else np.array(col_units, dtype=object).reshape(1, -1),
                "name": f"{inst}.{base}" if inst else base,
                "columns": np.array(cols, dtype=object).reshape(1, -1)}
        out[_mat_name(inst, top)] = comp
    return out


def write_mat(result: "SimulationResult", path: str | os.PathLike) -> Path:
    """Write ``results.mat`` (MATLAB 5 format, :func:`scipy.io.savemat`), atomically.

    Variables:

    - ``signals``: a struct of components, each a struct of signals, each a struct with
      ``time`` (n x 1, s), ``values`` (n x k: a vector's elements side by side), ``unit`` (a cell
      array where the elements' units differ),
      ``name`` (``plant.phi``) and ``columns`` (:func:`mat_signals`). In MATLAB:
      ``r = load('results.mat'); plot(r.signals.plant.phi.time, r.signals.plant.phi.values)``.
    - ``data`` (n x m doubles, ``time`` first, the numeric columns in ``names`` order),
      ``names`` and ``units`` (1 x m cell arrays of char): the same numbers as one matrix.
    - ``status`` and ``scenario`` (char): how the run ended, the scenario's file name (no
      folder: a results file names no path of the machine it was made on).

    String columns are left out (``results.csv`` has them).
    """
    import io

    from scipy.io import savemat

    from .outputs import atomic_write

    names = [n for n in result.columns if result.data.dtype[n].kind == "f"]
    units = result.units
    data = np.column_stack([result.data[n] for n in names]) if len(result.data) else np.zeros((0, len(names)))
    cell = lambda xs: np.array([str(x) for x in xs], dtype=object).reshape(1, -1)
    scenario = str((result.metadata.get("scenario") or {}).get("path", ""))
    buf = io.BytesIO()
    savemat(buf, {"signals": mat_signals(result), "data": data, "names": cell(names),
                  "units": cell(units.get(n, "") for n in names), "status": result.status,
                  "scenario": scenario.replace("\\", "/").rsplit("/", 1)[-1]},
            do_compression=True, oned_as="column")
    return atomic_write(Path(path), buf.getvalue())


def write_run_json(directory: str | os.PathLike, meta: dict) -> Path:
    """Write ``directory/run.json`` atomically (the one function that writes it)."""
    from .outputs import atomic_write

    return atomic_write(Path(directory) / "run.json", json.dumps(meta, indent=2, default=str) + "\n")


def _csv_lines(block: np.ndarray) -> bytes:
    """Rows of floats as fmpy's ``write_csv`` writes them (shortest round-trip repr)."""
    if len(block) == 0:
        return b""
    return ("\n".join(",".join(map(str, row)) for row in block.tolist()) + "\n").encode("ascii")


class ResultsWriter:
    """Streams a run into a folder: ``run.json`` (status ``running``) first, rows appended
    to ``results.csv`` (and the String columns' to ``strings.csv``) as they are recorded,
    ``run.json`` replaced at the end.

    A crash at any moment (``SIGKILL``, ``abort()`` in an FMU) leaves ``run.json`` saying
    ``running`` beside the rows written so far (at most :data:`FLUSH_SECONDS` or
    :data:`FLUSH_ROWS` lost; a last line cut mid-row is dropped by :func:`load`).
    The caller holds the folder's lock and has removed an old run (see
    :func:`armcosim.outputs.prepare_output_dir`).
    """

    def __init__(self, directory: str | os.PathLike, *, flush_seconds: float | None = None,
                 flush_rows: int | None = None):
        self.directory = Path(directory)
        self.csv_path = self.directory / "results.csv"
        self.strings_path = self.directory / STRINGS_CSV
        self.flush_seconds = FLUSH_SECONDS if flush_seconds is None else flush_seconds
        self.flush_rows = FLUSH_ROWS if flush_rows is None else flush_rows
        self.rows_written = 0
        self.fd: int | None = None
        self.sfd: int | None = None
        self._last = 0.0
        self._meta: dict = {}
        #: True once the final run.json is written (by :meth:`finish` or :meth:`abandon`).
        self.done = False

    def start(self, columns: Sequence[str], meta: dict, *, string_columns: Sequence[str] = ()) -> None:
        """Write ``run.json`` (status ``running``) and the CSV header(s).

        ``columns``: every column, ``time`` first; those named in ``string_columns`` go to
        ``strings.csv`` (after its own ``time``), the others to ``results.csv``.
        """
        import socket
        import time

        from .outputs import append_bytes, open_new_for_append

        wanted = set(string_columns)
        strs = [c for c in columns if c in wanted]
        self._meta = {**meta, "status": "running", "partial": True, "error": None, "columns": list(columns),
                      "string_columns": strs,
                      "writer": {"pid": os.getpid(), "host": socket.gethostname(),
                                 "started": time.strftime("%Y-%m-%dT%H:%M:%S")}}
        write_run_json(self.directory, self._meta)
        self.fd = open_new_for_append(self.csv_path)
        append_bytes(self.fd, _header([c for c in columns if c not in wanted]), self.csv_path)
        if strs:
            self.sfd = open_new_for_append(self.strings_path)
            append_bytes(self.sfd, _header(["time", *strs]), self.strings_path)
        self._last = time.monotonic()

    def due(self, pending_rows: int) -> bool:
        """True when the rows waiting should be appended now."""
        import time

        return pending_rows >= self.flush_rows or (pending_rows > 0 and
                                                   time.monotonic() - self._last >= self.flush_seconds)

    def append(self, block: np.ndarray, strings: Sequence[Sequence[str]] = ()) -> None:
        """Append rows: ``block`` a 2-D float array in column order (``time`` first), and,
        with String columns, their rows (one tuple of ``str`` per row of ``block``)."""
        import time

        from .outputs import append_bytes

        if self.fd is None:
            raise RuntimeError("ResultsWriter.append before start()")
        append_bytes(self.fd, _csv_lines(block), self.csv_path)
        if self.sfd is not None:
            append_bytes(self.sfd, _string_lines(block[:, 0] if len(block) else (), strings), self.strings_path)
        self.rows_written += len(block)
        self._last = time.monotonic()

    def finish(self, result: "SimulationResult") -> None:
        """Append the rows not yet written, ``fsync``, then replace ``run.json`` with the final metadata.

        A write error on the rows (disk full, file too large) still replaces ``run.json``,
        as ``failed`` with the write error in its message (the rows already written are
        kept), then raises that error.
        """
        from .outputs import OutputError, path_problem

        if self.fd is None:
            raise RuntimeError("ResultsWriter.finish before start()")
        data = result.data
        write_error: OutputError | None = None
        try:
            rest = data[self.rows_written:]
            if len(rest):
                names = data.dtype.names
                numeric = [n for n in names if data.dtype[n] != object]
                strs = [n for n in names if data.dtype[n] == object]
                block = np.column_stack([rest[n].astype(np.float64) for n in numeric])
                self.append(block, list(zip(*(rest[n] for n in strs))) if strs else ())
            for fd, path in ((self.fd, self.csv_path), (self.sfd, self.strings_path)):
                if fd is not None:
                    try:
                        os.fsync(fd)
                    except OSError as e:
                        raise path_problem(path, "write the file", e, during_run=True) from None
        except OutputError as e:
            write_error = e
        finally:
            self.close()
        meta = {k: v for k, v in self._meta.items() if k != "writer"}
        meta.update(result.metadata)
        meta["partial"] = result.partial
        meta["error"] = result.error
        meta["rows"] = len(data)
        if write_error is not None:
            said = str(write_error)
            meta.pop("rows")        # the rows on disk: those whole lines the failed write left (load counts them)
            meta.update(status="failed", partial=True,
                        error=result.error if said in (result.error or "") else
                        (f"{result.error}; then {said}" if result.error else said))
        write_run_json(self.directory, meta)
        self.done = True
        if write_error is not None:
            raise write_error

    def abandon(self, status: str, message: str) -> None:
        """Replace ``run.json`` (still ``running``) by one with ``status`` and ``message`` when
        the run ends without a result to :meth:`finish` with (a second Ctrl-C, an error
        outside the stepping loop); the rows written so far stay.  Never raises."""
        from .outputs import OutputError

        self.close()
        if not self._meta or self.done:
            return
        meta = {k: v for k, v in self._meta.items() if k != "writer"}
        meta.update(status=status, partial=True, error=message, rows=self.rows_written)
        try:
            write_run_json(self.directory, meta)
            self.done = True
        except OutputError:
            pass

    def close(self) -> None:
        for attr in ("fd", "sfd"):
            fd = getattr(self, attr)
            if fd is not None:
                setattr(self, attr, None)
                try:
                    os.close(fd)
                except OSError:
                    pass


#: The side file of a run's String columns.  ``results.csv`` holds numbers only, so that
#: :func:`fmpy.util.read_csv` reads it (it converts every field with ``float``);
#: ``strings.csv`` holds ``time``, then one column per String variable, row for row.
STRINGS_CSV = "strings.csv"

#: A cell starting with one of these is a formula to a spreadsheet (CSV injection); it is
#: written with a ``'`` in front (a real leading ``'`` too), see :func:`encode_string_cell`.
_FORMULA_START = ("=", "+", "-", "@", "'")

_ESCAPES = {"\\": "\\\\", "\n": "\\n", "\r": "\\r", "\t": "\\t", "\0": "\\0"}
_UNESCAPES = {"\\": "\\", "n": "\n", "r": "\r", "t": "\t", "0": "\0"}


def encode_string_cell(value: str) -> str:
    r"""One String value as a ``strings.csv`` field (lossless: :func:`decode_string_cell` inverts it).

    1. ``\`` becomes ``\\``; newline, carriage return, tab and NUL become ``\n``, ``\r``,
       ``\t``, ``\0``; every other control character (U+0001-U+001F, U+007F) ``\xHH`` and a
       lone surrogate ``\uHHHH``.  So one line of the file is one row.
    2. A value then starting with ``=``, ``+``, ``-``, ``@`` or ``'`` gets a ``'`` in front:
       a spreadsheet shows it as text instead of running it as a formula.
    3. The field is quoted, an embedded ``"`` doubled (RFC 4180), so commas are data.
    """
    out = []
    for ch in str(value):
        o = ord(ch)
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif o < 0x20 or o == 0x7F:
            out.append(f"\\x{o:02x}")
        elif 0xD800 <= o <= 0xDFFF:
            out.append(f"\\u{o:04x}")
        else:
            out.append(ch)
    text = "".join(out)
    if text.startswith(_FORMULA_START):
        text = "'" + text
    return '"' + text.replace('"', '""') + '"'


def decode_string_cell(field: str) -> str:
    """The value :func:`encode_string_cell` wrote (``field`` already unquoted by a CSV reader).

    Raises
    ------
    ValueError
        An escape it does not write.
    """
    if field.startswith("'"):
        field = field[1:]
    if "\\" not in field:
        return field
    out, i, n = [], 0, len(field)
    while i < n:
        ch = field[i]
        if ch != "\\":
            out.append(ch)
            i += 1
            continue
        nxt = field[i + 1:i + 2]
        width = {"x": 2, "u": 4}.get(nxt)
        if nxt in _UNESCAPES:
            out.append(_UNESCAPES[nxt])
            i += 2
        elif width and len(field) >= i + 2 + width:
            out.append(chr(int(field[i + 2:i + 2 + width], 16)))
            i += 2 + width
        else:
            raise ValueError(f"unknown escape {field[i:i + 2]!r}")
    return "".join(out)


def _header(names: Sequence[str]) -> bytes:
    return (",".join('"' + c.replace('"', '""') + '"' for c in names) + "\n").encode("utf-8")


def _string_lines(times, rows: Sequence[Sequence[str]]) -> bytes:
    """``strings.csv`` lines: the row's time as :func:`_csv_lines` writes it, then each value encoded."""
    if not len(rows):
        return b""
    return "".join(str(float(t)) + "," + ",".join(encode_string_cell(x) for x in row) + "\n"
                   for t, row in zip(times, rows)).encode("utf-8")


def _complete_lines(path: str | os.PathLike, what: str) -> tuple[Path, list[bytes], int]:
    """``(path, lines, cut)`` of a streamed CSV (``results.csv``, ``strings.csv``): its complete lines
    without their newlines, and ``cut`` 1 when a last line cut mid-row by a crash was dropped."""
    from .outputs import check_input_file, path_problem

    p = check_input_file(path, what=what)
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise path_problem(p, "read the file", e) from None
    lines = raw.split(b"\n")
    cut = 0
    if lines and lines[-1] == b"":
        lines.pop()                        # the file ends with a complete line
    elif lines:
        lines.pop()                        # cut mid-line by a crash: not a row
        cut = 1
    return p, lines, cut


def read_strings_csv(path: str | os.PathLike) -> tuple[list[str], np.ndarray, list[list[str]], int]:
    """Read a ``strings.csv``: ``(names, times, rows, cut)``; ``names`` without ``time``,
    ``cut`` 1 when a last line cut by a crash was dropped.

    Raises
    ------
    OutputError
        Unreadable or damaged (the line is named).
    """
    import csv

    from .outputs import OutputError

    p, lines, cut = _complete_lines(path, "a strings.csv")
    if not lines:
        raise OutputError(p, "is empty (no header line): the run was killed before it wrote anything")
    try:
        header = next(csv.reader([lines[0].decode("utf-8")]))
        if not header or header[0] != "time":
            raise ValueError("line 1: the first column is not 'time'")
        times, rows = [], []
        for i, line in enumerate(lines[1:], start=2):
            fields = next(csv.reader([line.decode("utf-8")]), [])
            if len(fields) != len(header):
                raise ValueError(f"line {i} has {len(fields)} values, expected {len(header)} (the header's)")
            try:
                times.append(float(fields[0]))
                rows.append([decode_string_cell(f) for f in fields[1:]])
            except ValueError as e:
                raise ValueError(f"line {i}: {e}") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise OutputError(p, f"cannot be read ({e}); the file is damaged") from None
    return header[1:], np.array(times, dtype=np.float64), rows, cut


def _read_legacy_string_rows(names: Sequence[str], body: Sequence[bytes]) -> np.ndarray:
    """Rows of a results.csv written before String columns moved to ``strings.csv``: quoted
    String fields among the numbers (still read, so older run folders load)."""
    import csv
    rows = list(csv.reader([b.decode("utf-8") for b in body], quoting=csv.QUOTE_NONNUMERIC))
    is_str = [any(isinstance(r[j], str) for r in rows) for j in range(len(names))]
    data = np.empty(len(rows), dtype=[(n, object if st else np.float64) for n, st in zip(names, is_str)])
    for j, n in enumerate(names):
        data[n] = [r[j] for r in rows]
    return data


def describe_run_folder(directory: str | os.PathLike) -> str:
    """A few words on the run a folder holds: ``"status ok"``, ``"never finished"`` ..."""
    try:
        meta = json.loads((Path(directory) / "run.json").read_text())
    except (OSError, ValueError):
        return "no readable run.json"
    st = meta.get("status")
    return "never finished" if st == "running" else f"status {st}"


def _check_header(p: Path, names: Sequence[str]) -> None:
    """OutputError unless the header starts with ``time`` and its names are non-empty and
    each given once (issue 26: a duplicate column was a ValueError traceback from numpy)."""
    from .outputs import OutputError
    if names and names[0] != "time":
        raise OutputError(p, f"the first column is {names[0]!r}, expected 'time'; the file is damaged")
    seen: dict[str, int] = {}
    for j, n in enumerate(names, start=1):
        if not n:
            raise OutputError(p, f"column {j} of the header has no name; the file is damaged")
        if n in seen:
            raise OutputError(p, f"the header names column {n!r} twice (columns {seen[n]} and {j}); "
                                 "the file is damaged")
        seen[n] = j


def read_results_csv(path: str | os.PathLike, *, columns: Sequence[str] | None = None) -> tuple[np.ndarray, int]:
    """Read a ``results.csv``; return ``(data, cut)``: the complete rows, and 1 if a last line
    cut mid-row (a run killed while writing) was dropped, else 0.

    Raises
    ------
    OutputError
        Not a regular file, unreadable, or malformed before its last line.
    """
    from .outputs import OutputError

    p, lines, cut = _complete_lines(path, "a results.csv")
    if not lines:
        if columns is None:
            raise OutputError(p, "is empty (no header line): the run was killed before it wrote anything")
        names = list(columns)
    else:
        import csv  # a name may hold a comma (an FMI 3.0 matrix element "a.m[1,2]"): quoted in the header
        names = [n.strip() for n in next(csv.reader([lines[0].decode("utf-8", "replace")]))]
    body = lines[1:]
    _check_header(p, names)
    if any(b'"' in line for line in body):
        try:
            return _read_legacy_string_rows(names, body), cut
        except (ValueError, IndexError) as e:
            raise OutputError(p, f"cannot read its String columns ({e}); the file is damaged") from None
    dtype = np.dtype([(n, np.float64) for n in names])
    commas = len(names) - 1
    bad = [i for i, line in enumerate(body) if line.count(b",") != commas]
    if bad:
        i = bad[0]
        raise OutputError(p, f"line {i + 2} has {body[i].count(b',') + 1} values, expected {len(names)} "
                             f"(the header's); the file is damaged")
    try:
        flat = np.array(b",".join(body).split(b",") if body else [], dtype="S").astype(np.float64)
    except ValueError as e:
        raise OutputError(p, f"a value is not a number ({e}); the file is damaged") from None
    arr = flat.reshape(len(body), len(names))
    data = np.empty(len(body), dtype=dtype)
    for j, n in enumerate(names):
        data[n] = arr[:, j]
    return data, cut


def load(directory: str | os.PathLike) -> SimulationResult:
    """Read a run folder written by :meth:`SimulationResult.save` or a streamed run.

    A folder whose ``run.json`` says ``running`` loads as ``partial`` with an ``error``
    saying whether the run is still going (a live process holds the folder) or never
    finished (killed or crashed: the rows it wrote are kept).

    Raises
    ------
    OutputError
        One line: no such folder, no ``run.json`` (never started or not a run folder),
        unreadable or damaged files.
    """
    from .outputs import OutputError, check_input_file, folder_in_use, path_problem

    d = Path(directory)
    if not d.is_dir():
        raise OutputError(d, "no such run folder" if not d.exists() else "is not a folder; expected a run folder")
    rj = d / "run.json"
    if not rj.exists():
        if (d / "results.csv").exists():
            why = "has results.csv but no run.json: the run was interrupted while starting or being replaced"
        elif (d / "sweep.csv").exists() or (d / "sweep.journal").exists():
            why = ("is a sweep folder (sweep.csv), not a run folder: 'armcosim plot DIR' alone draws its metrics "
                   "against its axes; its runs' own folders are DIR/runs/* (sweep --per-run-csv)")
        else:
            why = "is not a run folder (no run.json)"
        raise OutputError(d, why)
    check_input_file(rj, what="a run.json")
    try:
        meta = json.loads(rj.read_text())
    except OSError as e:
        raise path_problem(rj, "read the file", e) from None
    except ValueError as e:
        raise OutputError(rj, f"is not valid JSON ({e})") from None
    if not isinstance(meta, dict):
        raise OutputError(rj, "is not a run.json (expected a JSON object)")
    csv_path = d / "results.csv"
    running = meta.get("status") == "running"
    strs = _string_column_names(meta, rj)
    numeric = [c for c in (_names(meta.get("columns"), rj, "columns") or ["time"]) if c not in set(strs)]
    if not csv_path.exists():
        if not running:
            raise OutputError(d, "has run.json but no results.csv")
        data, cut = read_results_csv_or_empty(numeric), 0
    else:
        data, cut = read_results_csv(csv_path, columns=numeric)
    if strs:
        data, scut = _with_strings(d, data, strs, running)
        cut = cut or scut
    error = meta.get("error")
    partial = bool(meta.get("partial"))
    if running:
        partial = True
        t = f", last t = {data['time'][-1]:.9g} s" if len(data) else ""
        if folder_in_use(d):
            error = f"the run is still going (another process is writing it); {len(data)} rows so far{t}"
        else:
            error = (f"the run never finished (run.json says 'running' and no process is writing it: killed or "
                     f"crashed); the {len(data)} rows it wrote are kept{t}")
    else:
        recorded = meta.get("rows")
        short = isinstance(recorded, int) and not isinstance(recorded, bool) and len(data) < recorded
        if short or cut:
            # a finished run whose files lost rows since (a copy cut short, a full disk): not complete
            partial = True
            said = (f"results.csv is cut short: it holds {len(data)} of the {recorded} rows run.json records"
                    if short else "results.csv ends in a cut line (dropped)")
            error = (error + "; " if error else "") + said
    return SimulationResult(data=data, metadata=meta, partial=partial, error=error)


def read_results_csv_or_empty(columns: Sequence[str]) -> np.ndarray:
    return np.empty(0, dtype=np.dtype([(n, np.float64) for n in columns]))


def _names(value, rj: Path, key: str) -> list[str]:
    from .outputs import OutputError

    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise OutputError(rj, f"'{key}' is not a list of column names (edited by hand?)")
    return value


def _string_column_names(meta: dict, rj: Path) -> list[str]:
    return _names(meta.get("string_columns"), rj, "string_columns")


def _with_strings(d: Path, data: np.ndarray, strs: Sequence[str], running: bool) -> tuple[np.ndarray, int]:
    """``data`` (from results.csv) with the String columns of ``strings.csv`` joined row for row;
    a crash between the two appends leaves one file a block longer: the common rows are kept."""
    from .outputs import OutputError

    sp = d / STRINGS_CSV
    if not sp.exists():
        if not running:
            raise OutputError(d, f"run.json names String columns ({', '.join(strs)}) but there is no {STRINGS_CSV}")
        names, times, rows, cut = list(strs), np.empty(0), [], 0
    else:
        names, times, rows, cut = read_strings_csv(sp)
    if list(names) != list(strs):
        raise OutputError(sp, f"its columns ({', '.join(names)}) are not the String columns run.json names "
                              f"({', '.join(strs)}); the file is damaged")
    n = min(len(data), len(rows))
    if not np.array_equal(times[:n], data["time"][:n]):
        raise OutputError(sp, "its times are not those of results.csv; the file is damaged")
    cut = cut or int(len(data) != len(rows))
    dtype = np.dtype([(f, data.dtype[f]) for f in data.dtype.names] + [(c, object) for c in strs])
    out = np.empty(n, dtype=dtype)
    for f in data.dtype.names:
        out[f] = data[f][:n]
    for j, c in enumerate(strs):
        out[c] = [r[j] for r in rows[:n]]
    return out, cut
