"""Fotouhi et al. 1999: adaptive computed-torque control of a two-link rigid manipulator.

- :mod:`.reference`: the monolithic scipy reference of the closed loop (the test oracle);
- :mod:`.metrics`: settling times, error peaks, path deviation of a run;
- :mod:`.sweep_metrics`: the metric columns of ``armcosim sweep`` for this paper's systems;
- :mod:`.figures`: the paper's figures 3-10 and 13 (``armcosim plot``);
- :mod:`.analysis`: linear analysis with python-control (``armcosim analyze``).
"""
from __future__ import annotations

from .. import Paper
from .figures import FIGURES
from .sweep_metrics import SWEEP_METRICS_HELP, metric_unit, recognizes, sweep_metrics, truth_warnings

__all__ = ["PAPER"]

#: What this paper offers the core (see :class:`armcosim.papers.Paper`).
PAPER = Paper(name="fotouhi1999",
              title="Fotouhi-C, Szyszkowski, Nikiforuk & Gupta 1999: parameter identification and trajectory "
                    "following of a two-link rigid manipulator",
              figures=FIGURES, recognizes=recognizes, sweep_metrics=sweep_metrics,
              commands=(("analyze", "armcosim.papers.fotouhi1999.analysis.cli"),),
              sweep_metrics_help=SWEEP_METRICS_HELP, metric_unit=metric_unit,
              warnings=truth_warnings)
