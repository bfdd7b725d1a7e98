"""One truth for the Ge 2000 loops: the controller's ``p_true`` against the plant's ``P``.

The controllers' monitoring outputs (the Lyapunov function V, the true norms ||M^1||, ||C^1||,
||G^1||) take the true P from their parameter ``p_true[1..7]``; the plant's P is its printed
vector (``use_paper_P = true``) or is computed from its masses (eqs. of section 4,
:func:`armcosim.models.coop.plant_P`). P is not a parameter of the plant, so no parameter
connection can carry it: a scenario whose two disagree gets one warning naming both.
"""
from __future__ import annotations

PLANTS = ("CoopArmsPlant",)
CONTROLLERS = ("CoopAdaptiveController", "CoopRBFController")


def _role(system, models):
    return next((info for info in system.components if info.model_name in models), None)


def recognizes(system) -> bool:
    """True if ``system`` has the Ge plant and one of its controllers."""
    return _role(system, PLANTS) is not None and _role(system, CONTROLLERS) is not None


def truth_warnings(system) -> list[str]:
    """One warning when the controller's ``p_true`` is not the plant's P."""
    from ...models.coop import CoopGeometry, CoopInertia, plant_P   # numpy: not at import (armcosim --help)
    from ..values import initial_value

    plant, ctrl = _role(system, PLANTS), _role(system, CONTROLLERS)
    if plant is None or ctrl is None:
        return []
    try:
        inertia = CoopInertia(**{k: float(initial_value(plant, k)) for k in CoopInertia._fields})
        geometry = CoopGeometry(**{k: float(initial_value(plant, k)) for k in CoopGeometry._fields})
        paper = bool(initial_value(plant, "use_paper_P"))
        truth = [float(x) for x in plant_P(parameter_set="paper" if paper else "physical",
                                           inertia=inertia, geometry=geometry)]
        copy = [float(initial_value(ctrl, f"p_true[{k}]")) for k in range(1, len(truth) + 1)]
    except (TypeError, ValueError):       # a variable missing or not a number: nothing to compare
        return []
    if all(abs(a - b) <= 1e-12 * max(1.0, abs(a)) for a, b in zip(truth, copy)):
        return []
    show = lambda xs: "[" + ", ".join(f"{x:.6g}" for x in xs) + "]"   # noqa: E731
    how = "the printed P (use_paper_P = true)" if paper else "computed from its masses (use_paper_P = false)"
    return [f"{system.scenario.path.name}: {ctrl.name}.p_true = {show(copy)} but the plant's P is {show(truth)}, "
            f"{how}: the monitoring outputs (V, the true norms) are measured against the controller's copy; "
            f"set {ctrl.name}.p_true = {show(truth)}"]
