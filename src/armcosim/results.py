"""Simulation results: one structured array plus metadata, saved as ``results.csv`` + ``run.json``.

``results.csv`` is written with :func:`fmpy.util.write_csv` (first column ``time``,
then ``instance.variable`` columns), so :func:`fmpy.util.read_csv` and fmpy's
plotting read it unchanged.  ``run.json`` holds the metadata: the scenario's path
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

__all__ = ["SimulationResult", "load"]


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
                       metadata: dict, error: str | None) -> "SimulationResult":
        """Build from the master's float recording (column 0 = time, ``index`` picks the others)."""
        dtype = np.dtype([("time", np.float64)] + [(n, np.float64) for n in names])
        data = np.empty(len(rec), dtype=dtype)
        data["time"] = rec[:, 0]
        for n, j in zip(names, index):
            data[n] = rec[:, j]
        return cls(data=data, metadata=metadata, partial=partial, error=error)

    @property
    def columns(self) -> list[str]:
        """Field names (``time`` first)."""
        return list(self.data.dtype.names)

    @property
    def time(self) -> np.ndarray:
        return self.data["time"]

    def __getitem__(self, name: str) -> np.ndarray:
        """``result["plant.phi[1]"]``: one column."""
        return self.data[name]

    def final(self, name: str) -> float:
        """The last recorded value of a column."""
        return float(self.data[name][-1])

    def save(self, directory: str | os.PathLike) -> Path:
        """Write ``results.csv`` and ``run.json`` into ``directory`` (created); return it."""
        from fmpy.util import write_csv

        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        write_csv(str(d / "results.csv"), self.data)
        meta = dict(self.metadata)
        meta["partial"] = self.partial
        meta["error"] = self.error
        (d / "run.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
        return d


def load(directory: str | os.PathLike) -> SimulationResult:
    """Read a run folder written by :meth:`SimulationResult.save`."""
    from fmpy.util import read_csv

    d = Path(directory)
    meta = json.loads((d / "run.json").read_text())
    data = read_csv(str(d / "results.csv"))
    return SimulationResult(data=data, metadata=meta, partial=bool(meta.get("partial")), error=meta.get("error"))
