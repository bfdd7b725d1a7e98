"""Signal tables: recorded input signals (time and one column per input) that drive a component's inputs.

A table is a CSV file (the FMI Cross-Check's ``*_in.csv``, what ``fmpy.util.write_csv`` writes: a header
line ``time,u,"v[1]"`` then one row per sample), or from Python a numpy structured array (``time`` first,
as ``fmpy.simulate_fmu(input=...)`` takes it) or a mapping of names to 1-D arrays. A header name may carry
a unit as ``name [unit]`` (a space before the bracket: ``u[1]`` is an array element), checked against the
FMU's unit of the variable.

It is read when the scenario is resolved against the FMUs (not when the scenario file is loaded), once,
and checked here for what needs no FMU: a first column of times that are finite and never decrease (two
rows with one time make a step there), at least one row, finite values, no name twice. Names, types,
units and causalities are checked against the FMU by :func:`armcosim.master.resolve`.

How a value is taken at a communication point ``t_k`` (:func:`sample`), as ``fmpy.simulate_fmu`` does for
co-simulation: a Real input with ``interpolation = "linear"`` (the default) is interpolated linearly
between the rows around ``t_k``; Integer, Boolean and Enumeration inputs, Real inputs of variability
``discrete`` and every input under ``interpolation = "hold"`` take the last row at or before ``t_k``. At a
time given twice, the later row holds from that time on (the value after the step). Before the first row
the first is held, after the last row the last. A row time within ``1e-9`` step of ``t_k`` counts as
``t_k`` (times written as decimal text are not exactly ``start + k*step``).
"""
from __future__ import annotations

import csv
import io
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["INTERPOLATIONS", "InputTable", "SignalTable", "sample"]

#: The values of ``interpolation``.
INTERPOLATIONS = ("linear", "hold")

_UNIT_RE = re.compile(r"^(.*\S)\s+\[([^\[\]]+)\]$")


@dataclass(frozen=True)
class InputTable:
    """The signal table of one component, as the scenario gives it (not read yet).

    Attributes
    ----------
    component : str
        The instance whose inputs the columns drive (columns are its variable names).
    origin : str
        Where it was given, for messages: ``"[components.m].inputs"`` or ``"--input m=..."``.
    file : pathlib.Path or None
        A CSV file (relative paths already resolved against the scenario's folder).
    data : numpy structured array, mapping or None
        From Python instead of a file.
    interpolation : {"linear", "hold"}
    """

    component: str
    origin: str
    file: Path | None = None
    data: Any = None
    interpolation: str = "linear"
    #: The file as the user wrote it (messages name it so, as they name the scenario file).
    given: str | None = None

    @property
    def label(self) -> str:
        """The file as given (else its path), or ``"the array given"``, for messages."""
        if self.file is None:
            return "the array given"
        return self.given or str(self.file)

    def read(self) -> "SignalTable":
        """The table, read and checked (:class:`ValueError` with one line per problem otherwise).

        A file is read once per process while its size and modification time stay the same (a scenario
        is checked when loaded and again when run).
        """
        if self.file is None:
            names, values = _from_python(self.data)
            return SignalTable.checked(names, values, where=self.label)
        try:
            st = self.file.stat()
            key = (str(self.file), st.st_size, st.st_mtime_ns)
        except OSError:
            key = None
        hit = _CACHE.get(key) if key else None
        if hit is None:
            names, values = _read_csv(self.file, self.label)
            hit = SignalTable.checked(names, values, where=self.label)
            if key:
                _CACHE.clear()           # one table kept: enough for load-then-run, never a growing cache
                _CACHE[key] = hit
        return hit


_CACHE: dict[tuple, "SignalTable"] = {}


@dataclass(frozen=True)
class SignalTable:
    """A checked table: ``time`` (n,), ``columns`` (names), ``units`` (None each where not given), ``values`` (n, m)."""

    time: np.ndarray
    columns: tuple[str, ...]
    units: tuple[str | None, ...]
    values: np.ndarray

    @classmethod
    def checked(cls, names: list[str], values: np.ndarray, *, where: str) -> "SignalTable":
        problems = []
        if len(names) < 2:
            problems.append(f"{where}: expected a time column and at least one input column, got "
                            f"{len(names)} column{'s' if len(names) != 1 else ''}")
        if values.shape[0] < 1:
            problems.append(f"{where}: no rows (expected at least one)")
        cols, units = [], []
        for n in names[1:]:
            m = _UNIT_RE.match(n)
            cols.append(m.group(1) if m else n.strip())
            units.append(m.group(2).strip() if m else None)
        seen = set()
        for n in cols:
            if n in seen:
                problems.append(f"{where}: column {n!r} given twice")
            seen.add(n)
        if not problems:
            t = values[:, 0]
            bad = np.flatnonzero(~np.isfinite(values))
            if bad.size:
                r, c = divmod(int(bad[0]), values.shape[1])
                problems.append(f"{where}: row {r + 1} (time {float(values[r, 0])!r}), column {names[c]!r}: "
                                f"{float(values[r, c])!r} is not finite; expected finite numbers")
            back = np.flatnonzero(np.diff(t) < 0)
            if back.size:
                r = int(back[0]) + 1
                problems.append(f"{where}: time goes back at row {r + 1} ({float(t[r])!r} after {float(t[r - 1])!r}); expected "
                                "times that never decrease (a time given twice is a step)")
        if problems:
            raise ValueError("\n".join(problems))
        time, vals = np.ascontiguousarray(values[:, 0]), np.ascontiguousarray(values[:, 1:])
        time.flags.writeable = vals.flags.writeable = False        # shared by every run of the scenario
        return cls(time=time, columns=tuple(cols), units=tuple(units), values=vals)


def _read_csv(file: Path, path: str) -> tuple[list[str], np.ndarray]:
    """Header names and rows of ``file``; messages name it ``path`` (as the user gave it)."""
    from ..safeio import FileRefused, read_regular

    try:
        text = read_regular(file, "input signal table").decode("utf-8-sig")
    except FileRefused as e:
        raise ValueError(str(e).replace(str(file), path, 1)) from None
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    first, _, rest = text.partition("\n")
    names = next(csv.reader([first]), [])
    if not rest.strip():
        return names, np.zeros((0, len(names)))
    try:
        values = np.loadtxt(io.StringIO(rest), delimiter=",", ndmin=2, dtype=float)
    except ValueError as e:          # numpy names the line (counted from the first data line)
        raise ValueError(f"{path}: {_loadtxt_message(e)}; expected {len(names)} numbers a row "
                         f"({', '.join(names[:4])}{', ...' if len(names) > 4 else ''})") from None
    if values.shape[1] != len(names):
        raise ValueError(f"{path}: the header names {len(names)} columns, the rows have {values.shape[1]}")
    return names, values


def _loadtxt_message(e: ValueError) -> str:
    msg = str(e)
    m = re.search(r"at row (\d+)", msg) or re.search(r"line (\d+)", msg)
    if m:   # numpy counts rows of what it was given: the header is line 1 of the file
        return f"line {int(m.group(1)) + 2}: {msg.split(':', 1)[0] if 'could not convert' in msg else msg}"
    return msg


def _from_python(data: Any) -> tuple[list[str], np.ndarray]:
    if isinstance(data, np.ndarray) and data.dtype.names:
        names = list(data.dtype.names)
        cols = [np.asarray(data[n], dtype=float) for n in names]
    elif isinstance(data, Mapping):
        names = [str(n) for n in data]
        cols = [np.asarray(data[n], dtype=float) for n in data]
    else:
        raise ValueError(f"expected a numpy structured array (time first) or a mapping of names to arrays, "
                         f"got {type(data).__name__}")
    lengths = {c.shape for c in cols}
    if any(c.ndim != 1 for c in cols) or len(lengths) > 1:
        raise ValueError(f"expected 1-D columns of one length, got shapes {', '.join(str(c.shape) for c in cols)}")
    return names, (np.column_stack(cols) if cols else np.zeros((0, 0)))


def sample(table: SignalTable, linear: np.ndarray, times: np.ndarray, tol: float) -> np.ndarray:
    """The table's values at ``times`` (k,), one row each: (k, m).

    ``linear`` (m,) says which columns are interpolated linearly; the others hold the last row at or
    before each time. ``tol``: a row within ``tol`` of a time counts as at that time.
    """
    t, V = table.time, table.values
    n = t.size
    idx = np.searchsorted(t, times + tol, side="right") - 1      # the last row at or before (after a step)
    out = V[np.clip(idx, 0, n - 1)].copy()                       # held; before the first row: the first
    if n > 1 and linear.any():
        inside = (idx >= 0) & (idx < n - 1)
        j = idx[inside]
        t0, t1, tt = t[j], t[j + 1], times[inside]
        w0 = (t1 - tt) / (t1 - t0)                                # as fmpy.simulation.Input.interpolate
        w0 = np.where(np.abs(tt - t0) <= tol, 1.0, w0)
        w1 = 1.0 - w0
        lin = w0[:, None] * V[j][:, linear] + w1[:, None] * V[j + 1][:, linear]
        sub = out[inside]
        sub[:, linear] = lin
        out[inside] = sub
    return out
