"""A Ge 2000 scenario as the references' inputs: the same Scenario the master runs.

:func:`ge_inputs` reads a scenario of the cooperating-arms loop (CoopArmsPlant +
CoopTrajectory + CoopAdaptiveController or CoopRBFController) through the one reader
(:func:`armcosim.papers.values.role_values`: the modelDescription start values, then the
scenario's settings) and returns the keyword arguments of
:func:`~armcosim.papers.ge2000.reference.reference_ge` /
:func:`~armcosim.papers.ge2000.reference.sampled_reference_ge` (model-based controller)
or of :func:`~armcosim.papers.ge2000.reference_rbf.rbf_setup` (RBF controller), so a test
compares the co-simulation of a scenario with the references of the very same numbers.
No master code is used.

What the references cannot express is refused (ValueError): timed events, and the three
components disagreeing on the geometry d1, d2 (a, b: plant and trajectory).  The plant's
``x0``, ``dx0`` are checked against the constraint (101) as the plant FMU checks them; the
references derive the object's motion from ``theta`` (the reduced model (112)).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from ...models.coop import CoopGeometry, CoopInertia, check_consistent_state
from ...models.coop_control import CoopGains
from ...models.coop_rbf import RBFGains
from ...models.coop_trajectory import CoopPath
from ...scenario import Scenario
from ..values import role_values, scenario_of

__all__ = ["GeInputs", "ROLES", "ge_inputs"]

#: Role of each model of the loop.
ROLES = {"CoopArmsPlant": "plant", "CoopTrajectory": "trajectory", "CoopAdaptiveController": "controller",
         "CoopRBFController": "controller"}


@dataclass(frozen=True)
class GeInputs:
    """What :func:`ge_inputs` read.

    Attributes
    ----------
    controller : {"model-based", "rbf"}
        Which controller the scenario runs.
    t_end, step : float
        The experiment's stop time (its start must be 0) and step (s).
    n_substeps : int
        The plant's RK4 sub-steps per communication step.
    names : dict
        ``{role: instance name}``.
    kwargs : dict
        Model-based: ``parameter_set, inertia, geometry, path, gains, P_hat0, q0, qd0`` for
        :func:`reference_ge` / :func:`sampled_reference_ge`; RBF: the keywords of
        :func:`rbf_setup` (``gains, sigma2, sigma2_z, grid_q, grid_z, q_range, qd_range, w0``
        besides the plant's and path's).
    """

    controller: str
    t_end: float
    step: float
    n_substeps: int
    names: dict
    kwargs: dict = field(default_factory=dict)


def _vector(values: dict, name: str, n: int, convert=float) -> tuple:
    return tuple(convert(values[f"{name}[{i}]"]) for i in range(1, n + 1))


def ge_inputs(scenario: str | os.PathLike | Scenario, *, fmu_path: str | os.PathLike | None = None,
              stop: float | None = None, step: float | None = None) -> GeInputs:
    """The references' inputs for a Ge 2000 scenario.

    Parameters
    ----------
    scenario : path-like or Scenario
        A scenario file (read by :func:`armcosim.scenario.load_scenario`) or a loaded one.
    fmu_path : path-like, optional
        A folder searched for the FMUs; only with a file.
    stop, step : float, optional
        Override the experiment's stop time and step (s); only with a file.

    Returns
    -------
    GeInputs

    Raises
    ------
    ValueError
        A component that is not part of the loop, timed events, a start time other than 0,
        components that disagree on the geometry, or an initial state off the constraint.
    """
    rv = role_values(scenario_of(scenario, fmu_path=fmu_path, stop=stop, step=step), ROLES, what="Ge 2000")
    sc = rv.scenario
    where = str(sc.path)
    if rv.events:
        raise ValueError(f"{where}: the Ge 2000 references have no timed events ({len(sc.events)} given)")
    exp = sc.experiment
    if exp.start != 0.0:
        raise ValueError(f"{where}: the Ge 2000 references start at t = 0, the scenario at {exp.start!r} s")
    P, T, C = rv.values["plant"], rv.values["trajectory"], rv.values["controller"]
    geometry = CoopGeometry(d1=float(P["d1"]), d2=float(P["d2"]), a=float(P["a"]), b=float(P["b"]))
    for role, vals, keys in (("trajectory", T, ("d1", "d2", "a", "b")), ("controller", C, ("d1", "d2"))):
        other = {k: float(vals[k]) for k in keys}
        if other != {k: getattr(geometry, k) for k in keys}:
            raise ValueError(f"{where}: the {role}'s geometry {other} differs from the plant's {geometry}")
    inertia = CoopInertia(m1=float(P["m1"]), m2=float(P["m2"]), I1=float(P["I1"]), I2=float(P["I2"]),
                          l1=float(P["l1"]), l2=float(P["l2"]), M2=float(P["M2"]), g=float(P["g"]))
    q0, qd0 = _vector(P, "theta0", 2), _vector(P, "dtheta0", 2)
    check_consistent_state(q0, qd0, float(P["x0"]), float(P["dx0"]), geometry)
    path = CoopPath(obj_offset=float(T["obj_offset"]), obj_amplitude=float(T["obj_amplitude"]),
                    obj_omega=float(T["obj_omega"]), obj_phase=float(T["obj_phase"]),
                    tip_amplitude=float(T["tip_amplitude"]), tip_omega=float(T["tip_omega"]),
                    tip_phase=float(T["tip_phase"]), lambda_d=float(T["lambda_d0"]), elbow=float(T["elbow"]))
    kwargs: dict[str, Any] = dict(parameter_set="paper" if P["use_paper_P"] else "physical", inertia=inertia,
                                  geometry=geometry, path=path, q0=q0, qd0=qd0)
    if "grid_q[1]" in C:                    # the RBF controller
        kind = "rbf"
        kwargs.update(
            gains=RBFGains(Ke=_vector(C, "Ke", 2), K=_vector(C, "K", 2), k_lambda=float(C["k_lambda"]),
                           Ks=_vector(C, "Ks", 2), boundary=float(C["boundary"]), Gamma=float(C["Gamma"]),
                           Q=float(C["Q"]), U=float(C["U"])),
            sigma2=float(C["sigma2"]), sigma2_z=float(C["sigma2_z"]), grid_q=_vector(C, "grid_q", 2, int),
            grid_z=_vector(C, "grid_z", 4, int), q_range=(float(C["q_min"]), float(C["q_max"])),
            qd_range=(float(C["dq_min"]), float(C["dq_max"])), w0=float(C["w0"]))
    else:
        kind = "model-based"
        kwargs.update(gains=CoopGains(Ke=_vector(C, "Ke", 2), K=_vector(C, "K", 2), k_lambda=float(C["k_lambda"]),
                                      Gamma=_vector(C, "Gamma", 7)),
                      P_hat0=_vector(C, "p_hat0", 7))
    return GeInputs(kind, float(exp.stop), float(exp.step), int(P["n_substeps"]), dict(rv.names), kwargs)
