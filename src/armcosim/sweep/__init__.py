"""Parameter sweeps: a design of runs over one scenario, run serially, in a pool or on dask, one table out."""
from __future__ import annotations

from .runner import (Grid, RandomDraw, SweepResult, SweepSpecError, design, parse_vary, run_key, run_one,
                     summarize, sweep)

__all__ = ["Grid", "RandomDraw", "SweepResult", "SweepSpecError", "design", "parse_vary", "run_key", "run_one",
           "summarize", "sweep"]
