"""Linear analysis of the Fotouhi 1999 design with python-control.

* :mod:`.gains`      -- ψ, Ω, R and the identities (19), (21); Ω from ``control.lyap``.
* :mod:`.spr`        -- SPR report of G(s) = (s + ψ)/(s² + kv s + kp) per joint, with
  ``control.ispassive`` and KYP (SDP) cross-checks.
* :mod:`.appendix1`  -- Γ estimate of eq. (41) for an identification time t_x.
* :mod:`.linearize`  -- error dynamics (15); plant + computed-torque loop as ``control.nlsys``,
  linearised along the case-1 trajectory.
* :mod:`.plots`      -- Bode, Nyquist and SPR-map PNGs.
* :mod:`.cli`        -- ``armcosim analyze gains|sweep``.
"""
from .gains import DesignReport, design_report
from .spr import SPRReport, spr_report

__all__ = ["DesignReport", "SPRReport", "design_report", "spr_report"]
