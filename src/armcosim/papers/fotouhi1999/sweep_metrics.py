"""Sweep metrics of a Fotouhi run: the columns ``armcosim sweep`` writes for this paper's systems.

A system is recognised by its controller's model name (:data:`CONTROLLERS`). The metrics:
``final:<c>.p_hat[k]`` (and e_x, e_Phi, resets), ``settle5:`` / ``settle2:`` (5 % / 2 %
settling times of each estimated slot against the plant's true value, s, nan if not
settled; one column per interval between payload events), ``max_abs_e_after_1s:`` (nan for
runs shorter than 1 s), ``max_abs_e:``, ``max_abs_de:``, ``peak_abs_tau:``,
``max_tip_error_m`` (tip to desired point), ``max_path_deviation_m`` (tip to the ellipse)
and ``resets``, from :func:`~armcosim.papers.fotouhi1999.metrics.fotouhi_summary`.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ..values import initial_value
from .metrics import fotouhi_summary, true_values

__all__ = ["CONTROLLERS", "PLANTS", "SLOT_TO_PLANT", "SWEEP_METRICS_HELP", "TRAJECTORIES", "metric_unit", "recognizes",
           "sweep_metrics"]

#: Estimated-parameter slots of the controller (tlrm.LINEAR_PARAMETERS) -> plant parameter.
SLOT_TO_PLANT = ("m_a", "m_b", "m1", "m2", "I1", "I2", "fv[1]", "fv[2]", "fc[1]", "fc[2]")
CONTROLLERS = ("AdaptiveComputedTorque", "AdaptiveComputedTorqueC")
PLANTS = ("TwoLinkArm", "TwoLinkArmC")
TRAJECTORIES = ("EllipseTrajectory", "EllipseTrajectoryC")


SWEEP_METRICS_HELP = """\
Metrics of a Fotouhi loop (plant TwoLinkArm, trajectory EllipseTrajectory, controller
AdaptiveComputedTorque or their C twins):
  final:C.p_hat[k], final:C.e_x, final:C.e_Phi   last value of each estimated slot and norm
  settle5:C.p_hat[k], settle2:C.p_hat[k]          settling time (s) to within 5 % / 2 % of the
                                                  true value, from the last change of the truth
  max_abs_e_after_1s:C.e[j]                       max |e_j| (rad) after t = 1 s
  max_abs_e:C.e[j], max_abs_de:C.de[j]            max |e_j| (rad), max |de_j| (rad/s)
  peak_abs_tau:C.tau[j]                           max |tau_j| (N.m)
  max_tip_error_m                                 max distance tip - desired point (m)
  max_path_deviation_m                            max distance of the tip to the ellipse (m)
  resets                                          number of estimate resets (eqs. 32-33)"""


def metric_unit(column: str) -> str | None:
    """The unit of one of :func:`sweep_metrics`' columns where it is not that of the variable it
    names: settling times in s, the tip distances in m, ``resets`` a count (``None`` otherwise)."""
    if column.startswith(("settle5:", "settle2:")):
        return "s"
    if column in ("max_tip_error_m", "max_path_deviation_m"):
        return "m"
    if column == "resets":
        return "1"
    return None


def _role(system, models: Sequence[str]):
    for info in system.components:
        if info.model_name in models:
            return info
    return None


def ephi_unavailable(controller: str, estimated, bound_targets) -> str | None:
    """Why the controller's e_Phi does not measure against the plant's truth, or None.

    e_Phi (eq. 17) compares the estimates with ``p_true[k]``; the truth lives in the plant
    (its parameters and events), which gives it to the controller by a connection from a
    parameter to a parameter (``plant.m_b -> controller.p_true[2]``). An estimated slot
    whose ``p_true`` no such connection sets holds a value of its own (the FMU's default or
    one typed into the scenario), which the plant's ``--set``/events do not follow: e_Phi
    is then unavailable (a foreign plant that has no such parameter, say).
    """
    bound = set(bound_targets)
    missing = [f"{controller}.p_true[{k}]" for k in estimated if f"{controller}.p_true[{k}]" not in bound]
    if not missing:
        return None
    return (f"{', '.join(missing)} not connected to the plant's parameters (e.g. plant.m_b -> "
            f"{controller}.p_true[2]): e_Phi is not measured against the plant's truth")


def truth_warnings(system) -> list[str]:
    """One warning when the controller's e_Phi is not measured against the plant's truth
    (:func:`ephi_unavailable`): what ``armcosim validate``/``run`` print for such a scenario."""
    ctrl = _role(system, CONTROLLERS)
    if ctrl is None:
        return []
    est = [k for k in range(1, len(SLOT_TO_PLANT) + 1) if initial_value(ctrl, f"estimate[{k}]")]
    why = ephi_unavailable(ctrl.name, est, [".".join(lk.target) for lk in getattr(system, "parameter_links", ())])
    if why is None:
        return []
    return [f"{system.scenario.path.name}: {why}; its e_Phi is unavailable in the sweep metrics and figures "
            f"(docs/scenario-format.md, \"Parameter connections\")"]


def recognizes(system) -> bool:
    """True if ``system`` has this paper's adaptive computed-torque controller."""
    return _role(system, CONTROLLERS) is not None


def sweep_metrics(result, system) -> dict[str, Any] | None:
    """The metric columns of one run, or ``None`` if the system is not a Fotouhi loop.

    Parameters
    ----------
    result : SimulationResult
        With at least one row.
    system : System
        The resolved system of the run (for the true parameter values and events).
    """
    data = result.data
    names = set(data.dtype.names)
    out: dict[str, Any] = {}
    ctrl, plant, traj = _role(system, CONTROLLERS), _role(system, PLANTS), _role(system, TRAJECTORIES)
    if ctrl is None:
        return None
    c = ctrl.name
    est = [k for k in range(1, len(SLOT_TO_PLANT) + 1) if initial_value(ctrl, f"estimate[{k}]")]
    truth = {}
    if plant is not None:
        initial = {SLOT_TO_PLANT[k - 1]: initial_value(plant, SLOT_TO_PLANT[k - 1]) for k in est}
        slots = {SLOT_TO_PLANT[k - 1]: f"p_hat[{k}]" for k in est if initial[SLOT_TO_PLANT[k - 1]] is not None}
        events = [(ev.time, var.name, value) for ev in system.events
                  for comp, var, value in ev.settings if comp == plant.name]
        truth = {slots[name]: pieces for name, pieces in
                 true_values(initial, events, tuple(slots), t0=float(data["time"][0])).items()}
    t = data["time"]
    after = 1.0
    short = float(t[-1]) < after - 1e-12
    ellipse = None
    if traj is not None and plant is not None:
        geo = {k: initial_value(traj, k) for k in ("y0", "z0", "a", "b", "theta")}
        if all(isinstance(v, float) for v in geo.values()):
            ellipse = geo
    s = fotouhi_summary(data, controller=c, plant=plant.name if plant else "plant",
                        trajectory=traj.name if traj else "trajectory", truth=truth,
                        after=float(t[0]) if short else after, ellipse=ellipse)
    for k in est:
        out[f"final:{c}.p_hat[{k}]"] = float(data[f"{c}.p_hat[{k}]"][-1])
    for v in ("e_x", "e_Phi"):
        if f"{c}.{v}" in names:
            out[f"final:{c}.{v}"] = float(data[f"{c}.{v}"][-1])
    if f"final:{c}.e_Phi" in out and ephi_unavailable(
            c, est, [".".join(lk.target) for lk in getattr(system, "parameter_links", ())]):
        out[f"final:{c}.e_Phi"] = math.nan       # not the plant's truth: unavailable, not wrong
    for kind, label in (("settling_5pct", "settle5"), ("settling_2pct", "settle2")):
        for slot, values in s[kind].items():
            if len(values) == 1:
                out[f"{label}:{c}.{slot}"] = values[0]
            else:
                for i, v in enumerate(values, start=1):
                    out[f"{label}:{c}.{slot}#{i}"] = v
    for j in (1, 2):
        out[f"max_abs_e_after_1s:{c}.e[{j}]"] = math.nan if short else s["max_abs_e_after_1s"][j - 1]
    for j in (1, 2):
        out[f"max_abs_e:{c}.e[{j}]"] = s["max_abs_e"][j - 1]
    for j in (1, 2):
        out[f"max_abs_de:{c}.de[{j}]"] = s["max_abs_de"][j - 1]
    for j in (1, 2):
        out[f"peak_abs_tau:{c}.tau[{j}]"] = s["peak_abs_tau"][j - 1]
    for k in ("max_tip_error_m", "max_path_deviation_m"):
        if k in s:
            out[k] = s[k]
    if "resets" in s:
        out["resets"] = s["resets"]
    return out
