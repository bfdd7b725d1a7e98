"""The hand-written C FMUs (``fmus/c/``): their variables and structure.

``TwoLinkArmC`` is the FMI 2.0 co-simulation twin of the pythonfmu plant ``TwoLinkArm``
(``fmus/arm_plant_fmu.py``): the same variable names, value references, causalities, units,
parameters, start values and integrator, written in C (``fmus/c/two_link_arm.c``).
A new C FMU is one more :class:`~fmubuild.c_fmus.CModel` in :data:`MODELS`.
"""
from .c_fmus import CModel

# (name, causality, variability, type, start, unit, min, description); the value reference is
# the position in this list and must equal the enum in two_link_arm.c (and the pythonfmu plant).
_P, _I, _O = "parameter", "input", "output"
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
    ("phi0[1]", _P, "fixed", "Real", 0.0, "rad", None, "initial angle of joint 1"),
    ("phi0[2]", _P, "fixed", "Real", 0.0, "rad", None, "initial angle of joint 2"),
    ("dphi0[1]", _P, "fixed", "Real", 0.0, "rad/s", None, "initial angular velocity of joint 1"),
    ("dphi0[2]", _P, "fixed", "Real", 0.0, "rad/s", None, "initial angular velocity of joint 2"),
    ("n_substeps", _P, "fixed", "Integer", 1, None, 1, "RK4 sub-steps per communication step"),
    ("tau[1]", _I, "continuous", "Real", 0.0, "N.m", None, "torque of the motor at joint 1"),
    ("tau[2]", _I, "continuous", "Real", 0.0, "N.m", None, "torque of the motor at joint 2"),
    ("phi[1]", _O, "continuous", "Real", None, "rad", None,
     "angle of joint 1 (joint 1 from the y axis, joint 2 relative to link 1)"),
    ("phi[2]", _O, "continuous", "Real", None, "rad", None,
     "angle of joint 2 (joint 1 from the y axis, joint 2 relative to link 1)"),
    ("dphi[1]", _O, "continuous", "Real", None, "rad/s", None, "angular velocity of joint 1"),
    ("dphi[2]", _O, "continuous", "Real", None, "rad/s", None, "angular velocity of joint 2"),
    ("ddphi[1]", _O, "continuous", "Real", None, "rad/s2", None,
     "angular acceleration of joint 1 at the current torque input"),
    ("ddphi[2]", _O, "continuous", "Real", None, "rad/s2", None,
     "angular acceleration of joint 2 at the current torque input"),
    ("ddphi_lag[1]", _O, "continuous", "Real", None, "rad/s2", None,
     "angular acceleration of joint 1 under the torque of the last step"),
    ("ddphi_lag[2]", _O, "continuous", "Real", None, "rad/s2", None,
     "angular acceleration of joint 2 under the torque of the last step"),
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

#: Every C FMU that build_fmus.py builds.
MODELS = (
    CModel("TwoLinkArmC", ("two_link_arm.c",), VARIABLES, FEEDTHROUGH, INITIAL_EXTRA,
           "Two-link rigid manipulator, Fotouhi et al. 1999 eq. (2) and Appendix 2 (hand-written C; "
           "co-simulation with RK4 and model exchange)", states=STATES, derivative_deps=DERIVATIVE_DEPS),
)
