"""Parameter sweeps: a design of runs over one scenario, run serially, in a pool or on dask, one table out."""
from __future__ import annotations

from .design import Grid, RandomDraw, SweepSpecError, design, parse_vary, run_key
from .runner import run_one, summarize, sweep
from .table import SweepResult

__all__ = ["Grid", "RandomDraw", "SweepResult", "SweepSpecError", "design", "parse_vary", "run_key", "run_one",
           "summarize", "sweep"]
