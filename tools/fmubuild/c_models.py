"""The hand-written C FMUs (``fmus/c/``): their variables and structure.

``TwoLinkArmC`` is the FMI 2.0 co-simulation twin of the pythonfmu plant ``TwoLinkArm``
(``fmus/arm_plant_fmu.py``): the same variable names, value references, causalities, units,
parameters, start values and integrator, written in C (``fmus/c/two_link_arm.c``).
``EllipseTrajectoryC`` and ``AdaptiveComputedTorqueC`` are the twins of the pythonfmu
trajectory and controller (``fmus/c/ellipse_trajectory.c``, ``fmus/c/adaptive_controller.c``,
all three sharing the FMI plumbing of ``fmus/c/fmi2_common.h``).
A new C FMU is one more :class:`~fmubuild.c_fmus.CModel` in :data:`MODELS`.
"""
from .c_fmus import CModel

# (name, causality, variability, type, start, unit, min, description); the value reference is
# the position in this list and must equal the enum in two_link_arm.c (and the pythonfmu plant).
_P, _I, _O = "parameter", "input", "output"


def _joints(name, causality, variability, start, unit, description):
    """The Real variables ``name[1]``, ``name[2]`` (``{j}`` in ``description`` is the joint)."""
    return tuple((f"{name}[{j}]", causality, variability, "Real", start, unit, None,
                  description.format(j=j)) for j in (1, 2))


VARIABLES = (
    ("l1", _P, "fixed", "Real", 1.0, "m", 0.0, "length of the shoulder link"),
    ("l2", _P, "fixed", "Real", 1.0, "m", 0.0, "length of the elbow link"),
    ("lc1", _P, "fixed", "Real", 0.5, "m", 0.0, "centre of mass of the shoulder link from its joint"),
    ("lc2", _P, "fixed", "Real", 0.5, "m", 0.0, "centre of mass of the elbow link from its joint"),
    ("m1", _P, "tunable", "Real", 0.0, "kg", 0.0, "mass of the shoulder link (tunable)"),
    ("m2", _P, "tunable", "Real", 0.0, "kg", 0.0, "mass of the elbow link (tunable)"),
    ("I1", _P, "tunable", "Real", 0.0, "kg.m2", 0.0,
     "inertia of the shoulder link about its centre of mass (tunable)"),
    ("I2", _P, "tunable", "Real", 0.0, "kg.m2", 0.0,
     "inertia of the elbow link about its centre of mass (tunable)"),
    ("m_a", _P, "tunable", "Real", 4.0, "kg", 0.0, "point mass at the elbow joint (tunable)"),
    ("m_b", _P, "tunable", "Real", 2.0, "kg", 0.0, "payload: point mass at the tip (tunable)"),
    ("g", _P, "fixed", "Real", 9.81, "m/s2", None, "gravitational acceleration (along -z)"),
    ("fv[1]", _P, "tunable", "Real", 0.0, "N.m.s/rad", 0.0, "viscous friction coefficient of joint 1"),
    ("fv[2]", _P, "tunable", "Real", 0.0, "N.m.s/rad", 0.0, "viscous friction coefficient of joint 2"),
    ("fc[1]", _P, "tunable", "Real", 0.0, "N.m", 0.0, "Coulomb friction torque of joint 1"),
    ("fc[2]", _P, "tunable", "Real", 0.0, "N.m", 0.0, "Coulomb friction torque of joint 2"),
    *_joints("phi0", _P, "fixed", 0.0, "rad", "initial angle of joint {j}"),
    *_joints("dphi0", _P, "fixed", 0.0, "rad/s", "initial angular velocity of joint {j}"),
    ("n_substeps", _P, "fixed", "Integer", 1, None, 1, "RK4 sub-steps per communication step"),
    *_joints("tau", _I, "continuous", 0.0, "N.m", "torque of the motor at joint {j}"),
    *_joints("phi", _O, "continuous", None, "rad",
             "angle of joint {j} (joint 1 from the y axis, joint 2 relative to link 1)"),
    *_joints("dphi", _O, "continuous", None, "rad/s", "angular velocity of joint {j}"),
    *_joints("ddphi", _O, "continuous", None, "rad/s2",
             "angular acceleration of joint {j} at the current torque input"),
    *_joints("ddphi_lag", _O, "continuous", None, "rad/s2",
             "angular acceleration of joint {j} under the torque of the last step"),
    ("tip_y", _O, "continuous", "Real", None, "m", None, "tip position, y"),
    ("tip_z", _O, "continuous", "Real", None, "m", None, "tip position, z (up)"),
    ("energy", _O, "continuous", "Real", None, "J", None,
     "kinetic plus potential energy (potential zero at z = 0)"),
)
#: Direct feedthrough (output -> inputs it depends on at the same instant).
FEEDTHROUGH = {"ddphi[1]": ("tau[1]", "tau[2]"), "ddphi[2]": ("tau[1]", "tau[2]")}
#: During initialisation ``ddphi_lag`` is evaluated at the initial state and torque input.
INITIAL_EXTRA = {"ddphi_lag[1]": ("tau[1]", "tau[2]"), "ddphi_lag[2]": ("tau[1]", "tau[2]")}

#: Model exchange: the continuous states and their derivatives (der(phi) = dphi, der(dphi) = ddphi).
STATES = {"phi[1]": "dphi[1]", "phi[2]": "dphi[2]", "dphi[1]": "ddphi[1]", "dphi[2]": "ddphi[2]"}
_X = ("phi[1]", "phi[2]", "dphi[1]", "dphi[2]")
DERIVATIVE_DEPS = {"dphi[1]": ("dphi[1]",), "dphi[2]": ("dphi[2]",),
                   "ddphi[1]": _X + ("tau[1]", "tau[2]"), "ddphi[2]": _X + ("tau[1]", "tau[2]")}

# EllipseTrajectoryC: the twin of fmus/ellipse_trajectory_fmu.py (same order, so the same
# value references as pythonfmu gives the Python block)
TRAJECTORY_VARIABLES = tuple(
    [(name, _P, "fixed", "Real", start, unit, vmin, desc) for name, start, unit, vmin, desc in (
        ("y0", 0.5, "m", None, "ellipse centre, y"),
        ("z0", 0.5, "m", None, "ellipse centre, z"),
        ("a", 0.5, "m", 0.0, "semi-axis along the rotated y axis"),
        ("b", 0.23, "m", 0.0, "semi-axis along the rotated z axis"),
        ("theta", 0.7853981633974483, "rad", None, "rotation of the ellipse from the y axis"),
        ("omega", 0.5, "rad/s", None, "manoeuvre frequency"),
        ("l1", 1.0, "m", 0.0, "length of the shoulder link"),
        ("l2", 1.0, "m", 0.0, "length of the elbow link"))]
    + [("elbow", _P, "fixed", "Integer", 1, None, -1,
        "elbow branch: +1 gives phi2 >= 0 (paper), -1 the mirrored branch", 1)]
    + [(f"{name}[{j}]", _O, "continuous", "Real", None, unit, None, desc.format(j=j))
       for name, unit, desc in (("phi_d", "rad", "desired angle of joint {j}"),
                                ("dphi_d", "rad/s", "desired angular velocity of joint {j}"),
                                ("ddphi_d", "rad/s2", "desired angular acceleration of joint {j}"))
       for j in (1, 2)]
    + [("y_d", _O, "continuous", "Real", None, "m", None, "desired tip position, y"),
       ("z_d", _O, "continuous", "Real", None, "m", None, "desired tip position, z")])

_SLOTS = ("m_a", "m_b", "m1", "m2", "I1", "I2", "fv1", "fv2", "fc1", "fc2")
_SLOT_UNITS = ("kg", "kg", "kg", "kg", "kg.m2", "kg.m2", "N.m.s/rad", "N.m.s/rad", "N.m", "N.m")
_SLOT_DEFAULTS = ((3.0, 2.0, 6.0, 400.0, 4.0), (1.5, 1.0, 3.0, 180.0, 2.0)) + ((0.0, 0.0, 1e3, 100.0, 0.0),) * 8


def _controller_variables():
    """AdaptiveComputedTorqueC: the twin of fmus/adaptive_controller_fmu.py, in its declaration
    order (pythonfmu numbers Booleans and Reals in one sequence)."""
    v = []
    for name, unit, desc in (("kp", "1/s2", "position gain of joint {j}, eq. (6)"),
                             ("kv", "1/s", "velocity gain of joint {j}, eq. (6)"),
                             ("psi", "1/s", "filtered-error gain of joint {j}, eq. (14); 0 means eq. (29): kv/(1+kp)")):
        start = {"kp": 225.0, "kv": 30.0, "psi": 0.0}[name]
        v += [(f"{name}[{j}]", _P, "fixed", "Real", start, unit, 0.0, desc.format(j=j)) for j in (1, 2)]
    for name, start, desc in (("l1", 1.0, "length of the shoulder link"), ("l2", 1.0, "length of the elbow link"),
                              ("lc1", 0.5, "centre of mass of the shoulder link"),
                              ("lc2", 0.5, "centre of mass of the elbow link")):
        v.append((name, _P, "fixed", "Real", start, "m", 0.0, desc + " (known to the controller)"))
    v += [("g", _P, "fixed", "Real", 9.81, "m/s2", None, "gravitational acceleration known to the controller"),
          ("alpha", _P, "fixed", "Real", 0.0, "1/s", 0.0,
           "rate of the time-varying gain, eq. (34); 0 gives constant Gamma"),
          ("delta", _P, "fixed", "Real", 0.1, "1", 0.0,
           "reset margin delta of eqs. (13), (32)-(33), in the unit of each parameter")]
    for k, (nm, un, (p0, lo, hi, g0, pt)) in enumerate(zip(_SLOTS, _SLOT_UNITS, _SLOT_DEFAULTS), start=1):
        v += [(f"estimate[{k}]", _P, "fixed", "Boolean", k <= 2, None, None, f"estimate {nm} (slot {k})"),
              (f"p_hat0[{k}]", _P, "fixed", "Real", p0, un, None, f"initial estimate (or known value) of {nm}"),
              (f"p_low[{k}]", _P, "fixed", "Real", lo, un, None, f"lower bound p_l of {nm}, eq. (32)"),
              (f"p_high[{k}]", _P, "fixed", "Real", hi, un, None, f"upper bound p_h of {nm}, eq. (33)"),
              (f"gamma0[{k}]", _P, "fixed", "Real", g0, "1", 0.0, f"adaptation gain gamma_{k}(0) for {nm}, eq. (31)/(34)"),
              (f"R1[{k}]", _P, "fixed", "Real", 0.0, "1", 0.0, f"diagonal entry {k} of R1 in eq. (34)"),
              (f"gamma_max[{k}]", _P, "fixed", "Real", 1e9, "1", 0.0, f"saturation of gamma_{k}(t)"),
              (f"p_true[{k}]", _P, "tunable", "Real", pt, un, None,
               f"true value of {nm}, for the monitoring norm e_Phi only")]
    for name, unit, desc in (("phi", "rad", "measured angle"), ("dphi", "rad/s", "measured angular velocity"),
                             ("ddphi", "rad/s2", "measured angular acceleration"),
                             ("phi_d", "rad", "desired angle"), ("dphi_d", "rad/s", "desired angular velocity"),
                             ("ddphi_d", "rad/s2", "desired angular acceleration")):
        v += [(f"{name}[{j}]", _I, "continuous", "Real", 0.0, unit, None, f"{desc} of joint {j}") for j in (1, 2)]
    v += [(f"tau[{j}]", _O, "continuous", "Real", None, "N.m", None, f"control torque of joint {j}, eq. (5)")
          for j in (1, 2)]
    v += [(f"p_hat[{k}]", _O, "continuous", "Real", None, un, None, f"estimate of {nm}")
          for k, (nm, un) in enumerate(zip(_SLOTS, _SLOT_UNITS), start=1)]
    v += [(f"gamma[{k}]", _O, "continuous", "Real", None, "1", None, f"adaptation gain gamma_{k}(t) of {nm}")
          for k, nm in enumerate(_SLOTS, start=1)]
    v += [(f"e[{j}]", _O, "continuous", "Real", None, "rad", None, f"tracking error phi_d - phi of joint {j}, eq. (3)")
          for j in (1, 2)]
    v += [(f"de[{j}]", _O, "continuous", "Real", None, "rad/s", None, f"velocity error of joint {j}") for j in (1, 2)]
    v += [(f"e_f[{j}]", _O, "continuous", "Real", None, "rad/s", None, f"filtered error of joint {j}, eq. (14)")
          for j in (1, 2)]
    v += [("e_x", _O, "continuous", "Real", None, "1", None, "tracking error norm x' Omega x, eq. (17)"),
          ("e_Phi", _O, "continuous", "Real", None, "1", None,
           "parameter error norm Phi' Gamma^-1 Phi, eq. (17), from p_true"),
          ("resets", _O, "continuous", "Real", None, "1", None, "number of parameter resets (32)-(33) so far")]
    return tuple(v)


CONTROLLER_VARIABLES = _controller_variables()
_TAU_DEPS = tuple(f"{n}[{j}]" for n in ("phi", "phi_d") for j in (1, 2)) + tuple(
    f"{n}[{j}]" for n in ("dphi", "dphi_d") for j in (1, 2)) + ("ddphi_d[1]", "ddphi_d[2]")
CONTROLLER_FEEDTHROUGH = {
    "tau[1]": _TAU_DEPS, "tau[2]": _TAU_DEPS,
    **{f"e[{j}]": (f"phi[{j}]", f"phi_d[{j}]") for j in (1, 2)},
    **{f"de[{j}]": (f"dphi[{j}]", f"dphi_d[{j}]") for j in (1, 2)},
    **{f"e_f[{j}]": (f"phi[{j}]", f"phi_d[{j}]", f"dphi[{j}]", f"dphi_d[{j}]") for j in (1, 2)},
    "e_x": _TAU_DEPS[:8],
}

#: Every C FMU that build_fmus.py builds.
MODELS = (
    CModel("TwoLinkArmC", ("two_link_arm.c",), VARIABLES, FEEDTHROUGH, INITIAL_EXTRA,
           "Two-link rigid manipulator, Fotouhi et al. 1999 eq. (2) and Appendix 2 (hand-written C; "
           "co-simulation with RK4 and model exchange)", states=STATES, derivative_deps=DERIVATIVE_DEPS,
           headers=("fmi2_common.h",)),
    CModel("EllipseTrajectoryC", ("ellipse_trajectory.c",), TRAJECTORY_VARIABLES, {}, {},
           "Elliptical task-space trajectory and exact inverse kinematics, Fotouhi 1999 eq. (36) "
           "(hand-written C)", headers=("fmi2_common.h",)),
    CModel("AdaptiveComputedTorqueC", ("adaptive_controller.c",), CONTROLLER_VARIABLES,
           CONTROLLER_FEEDTHROUGH, {},
           "Adaptive computed-torque controller with payload identification, Fotouhi 1999 "
           "(hand-written C)", headers=("fmi2_common.h",)),
)
