"""Ge, Huang & Lee 2000: a two-link arm following a line on an object held by a prismatic manipulator.

- :mod:`.reference`: monolithic reference of the model-based adaptive loop (eqs 34, 42);
- :mod:`.reference_rbf`: references of the RBF neural-network loop (eqs 81, 86-88);
- :mod:`.figures`: the paper's figures 4-6 and 7-12 (``armcosim plot``).
"""
from __future__ import annotations

from .. import Paper
from .figures import FIGURES
from .truth import recognizes, truth_warnings

__all__ = ["PAPER"]

#: What this paper offers the core (see :class:`armcosim.papers.Paper`).
PAPER = Paper(name="ge2000",
              title="Ge, Huang & Lee 2000: model-based and neural-network-based adaptive control of two robotic "
                    "arms manipulating an object with relative motion",
              figures=FIGURES, recognizes=recognizes, warnings=truth_warnings)
