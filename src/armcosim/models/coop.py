"""Two arms and an object with relative motion: kinematics, constraint and dynamics.

Ge, Huang & Lee (2000), section 4 (the planar example of figure 3), with the general
model of section 2 specialised to it.

System
------
* Manipulator 1: a two-link arm in the vertical plane (gravity along -y), base at
  world point ``(a, 0)``, joint angles ``q1 = (theta1, theta2)`` (rad).
* Manipulator 2: one prismatic joint ``q2 = x`` (m) moving the object horizontally;
  the object frame origin is at ``r_o = (q2, b)`` (100).
* The tip of manipulator 1 stays on the line ``Phi(r_co) = x_co - y_co = 0`` drawn on
  the object (101); ``lambda`` (N) is the Lagrange multiplier of that constraint and the
  contact force on the arm tip is ``f_c = n_c * lambda`` (11).

Independent coordinates are ``q^1 = q1 = (theta1, theta2)`` (108); the object
coordinate follows from (109), ``q = q(q^1)`` (17).

Parameters
----------
Every dynamic equation here is written in terms of the 7-vector ``P`` of section 4,
``P = [p1, m2 d1 l2, I2 + m2 l2^2, (m1 l1 + m2 d1) g, m2 l2 g, M2 d1, M2 d2]``, so the
plant can be run either with the paper's printed ``P`` (:func:`paper_P`) or with the
one computed from the physical data (:func:`physical_P`); the two differ in ``p2``
(see ``docs/paper-notes.md (Ge 2000)``).  The object mass is ``M2 = p6 / d1``.

Drift control
-------------
The constrained motion is integrated in the independent coordinates ``q^1``: the
object position is *computed* from (109), never integrated, so the position constraint
(101) holds to rounding by construction and cannot drift.  Each evaluation solves the
three equations (two arm joints and the object) for ``(theta1'', theta2'', lambda)``
together (:func:`constrained_dynamics`); :func:`dynamics_residual` and
:func:`constraint_residuals` evaluate what is left of the unreduced equations (16)
and of the constraint at position, velocity and acceleration level.
:func:`constrained_dynamics_full` is a second, independent route (full coordinates,
Lagrange-multiplier/KKT system with optional Baumgarte terms) used as a cross-check.

All functions are pure, use only the standard library and numpy, and import nothing
outside this package.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ._errors import ModelDomainError

__all__ = [
    "CoopModelError", "CoopParameterError", "InconsistentStateError",
    "CoopGeometry", "CoopInertia", "PAPER_P", "PAPER_P_HAT0", "P_NAMES",
    "paper_P", "physical_P", "plant_P", "object_mass", "check_P",
    "tip_position", "tip_in_object", "object_position", "constraint",
    "object_from_arm", "object_rates", "contact_normal", "arm_jacobian", "jacobian",
    "ell", "L_matrix", "L_dot", "force_direction", "ReducedModel",
    "arm_mass_matrix", "arm_coriolis", "arm_gravity",
    "full_mass_matrix", "full_coriolis", "full_gravity",
    "reduced_model", "regressor", "constrained_dynamics", "constrained_dynamics_full",
    "dynamics_residual", "constraint_residuals", "mechanical_energy",
    "check_consistent_state", "plant_derivative", "plant_rk4_step",
]

Vec = Sequence[float] | np.ndarray

_SQRT2 = math.sqrt(2.0)
_INV_SQRT2 = 1.0 / _SQRT2


# --------------------------------------------------------------------------- errors
class CoopModelError(ModelDomainError):
    """Inputs to a cooperative-arms model equation are outside its domain (a ``ModelDomainError``)."""


class CoopParameterError(CoopModelError):
    """A parameter vector ``P`` or geometry that describes no physical system."""


class InconsistentStateError(CoopModelError):
    """An initial state that violates the constraint (101) or its time derivative."""


# ----------------------------------------------------------------------- parameters
class CoopGeometry(NamedTuple):
    """Geometry of figure 3 (m).

    Attributes
    ----------
    d1, d2 : float
        Link lengths of manipulator 1 (m).
    a : float
        Horizontal offset of manipulator 1's base from the world origin (m), (98).
    b : float
        Height of the object frame origin (m), (100).
    """

    d1: float = 0.3
    d2: float = 0.3
    a: float = 0.2
    b: float = 0.5


class CoopInertia(NamedTuple):
    """Mass and inertia data of section 4.

    Attributes
    ----------
    m1, m2 : float
        Link masses of manipulator 1 (kg).
    I1, I2 : float
        Link moments of inertia about their mass centres (kg m^2).
    l1, l2 : float
        Joint-to-mass-centre distances (m).
    M2 : float
        Mass of manipulator 2 together with the object (kg).
    g : float
        Gravitational acceleration (m/s^2).
    """

    m1: float = 0.1
    m2: float = 0.1
    I1: float = 0.3
    I2: float = 0.3
    l1: float = 0.15
    l2: float = 0.15
    M2: float = 0.2
    g: float = 9.8


#: The "true" parameters printed in section 4 (p2 does not follow from the data).
PAPER_P: tuple[float, ...] = (0.6, 0.04, 0.3, 0.44, 0.15, 0.06, 0.06)
#: The initial estimates of section 4.
PAPER_P_HAT0: tuple[float, ...] = (0.2, 0.01, 0.4, 0.4, 0.1, 0.2, 0.2)
#: Units of the seven parameters.
P_NAMES: tuple[str, ...] = (
    "p1 = I1 + m1 l1^2 + I2 + m2 (d1^2 + l2^2) [kg m^2]",
    "p2 = m2 d1 l2 [kg m^2]",
    "p3 = I2 + m2 l2^2 [kg m^2]",
    "p4 = (m1 l1 + m2 d1) g [N m]",
    "p5 = m2 l2 g [N m]",
    "p6 = M2 d1 [kg m]",
    "p7 = M2 d2 [kg m]",
)


def paper_P() -> np.ndarray:
    """The true parameter vector as printed in section 4, ``P = [0.6 0.04 0.3 0.44 0.15 0.06 0.06]``.

    Returns
    -------
    ndarray, shape (7,)
        Units as in :data:`P_NAMES`.
    """
    return np.array(PAPER_P, dtype=float)


def physical_P(inertia: CoopInertia = CoopInertia(), geometry: CoopGeometry = CoopGeometry()
               ) -> np.ndarray:
    """Parameter vector ``P`` of section 4 computed from the physical data.

    ``p1 = I1 + m1 l1^2 + I2 + m2 (d1^2 + l2^2)``, ``p2 = m2 d1 l2``,
    ``p3 = I2 + m2 l2^2``, ``p4 = (m1 l1 + m2 d1) g``, ``p5 = m2 l2 g``,
    ``p6 = M2 d1``, ``p7 = M2 d2``.

    Parameters
    ----------
    inertia : CoopInertia
        Masses (kg), inertias (kg m^2), mass-centre distances (m), M2 (kg), g (m/s^2).
    geometry : CoopGeometry
        Link lengths d1, d2 (m).

    Returns
    -------
    ndarray, shape (7,)
        With the section-4 data: ``[0.6135, 0.0045, 0.30225, 0.441, 0.147, 0.06, 0.06]``.
    """
    m1, m2, I1, I2, l1, l2, M2, g = inertia
    d1, d2 = geometry.d1, geometry.d2
    return np.array([
        I1 + m1 * l1 ** 2 + I2 + m2 * (d1 ** 2 + l2 ** 2),
        m2 * d1 * l2,
        I2 + m2 * l2 ** 2,
        (m1 * l1 + m2 * d1) * g,
        m2 * l2 * g,
        M2 * d1,
        M2 * d2,
    ])


def plant_P(*, parameter_set: str, inertia: CoopInertia = CoopInertia(),
            geometry: CoopGeometry = CoopGeometry()) -> np.ndarray:
    """The plant's true ``P`` for a scenario choice.

    Parameters
    ----------
    parameter_set : {"paper", "physical"}
        ``"paper"``: the printed vector (:func:`paper_P`); ``"physical"``: computed from
        ``inertia`` and ``geometry`` (:func:`physical_P`).
    inertia, geometry
        Physical data, used by ``"physical"`` only.

    Raises
    ------
    CoopParameterError
        Unknown ``parameter_set``.
    """
    if parameter_set == "paper":
        return paper_P()
    if parameter_set == "physical":
        return physical_P(inertia, geometry)
    raise CoopParameterError(
        f"parameter_set: expected 'paper' or 'physical', got {parameter_set!r}")


def object_mass(P: Vec, geometry: CoopGeometry = CoopGeometry()) -> float:
    """Object-plus-manipulator-2 mass ``M2 = p6 / d1`` (kg)."""
    return float(P[5]) / geometry.d1


def check_P(P: Vec, geometry: CoopGeometry = CoopGeometry(), *, rtol: float = 1e-9) -> None:
    """Reject a parameter vector that describes no physical plant.

    Checks: 7 finite entries; ``p6 / d1 == p7 / d2`` (one object mass, within ``rtol``);
    ``M2 > 0``; the arm inertia matrix ``M1(q1)`` positive definite for every ``theta2``,
    i.e. ``p3 > 0`` and ``p3 (p1 - p3) > p2^2``.

    Raises
    ------
    CoopParameterError
        Listing every violated condition, with the values found.
    """
    P = np.asarray(P, dtype=float)
    problems = []
    if P.shape != (7,):
        raise CoopParameterError(f"P: expected 7 entries, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        problems.append(f"P has non-finite entries: {P.tolist()}")
    else:
        d1, d2 = geometry.d1, geometry.d2
        if d1 <= 0 or d2 <= 0:
            problems.append(f"link lengths must be > 0, got d1={d1}, d2={d2}")
        else:
            m_a, m_b = P[5] / d1, P[6] / d2
            if m_a <= 0:
                problems.append(f"M2 = p6/d1 must be > 0, got {m_a}")
            if abs(m_a - m_b) > rtol * max(abs(m_a), abs(m_b)):
                problems.append(f"p6/d1 = {m_a} and p7/d2 = {m_b} give two object masses")
        if P[2] <= 0:
            problems.append(f"p3 = {P[2]} must be > 0")
        if P[2] * (P[0] - P[2]) <= P[1] ** 2:
            problems.append(
                f"M1 not positive definite: p3 (p1 - p3) = {P[2] * (P[0] - P[2])} <= p2^2 = {P[1] ** 2}")
    if problems:
        raise CoopParameterError("invalid parameter vector P: " + "; ".join(problems))


# ----------------------------------------------------------------------- kinematics
def tip_position(q1: Vec, geometry: CoopGeometry = CoopGeometry()) -> tuple[float, float]:
    """Tip of manipulator 1 in world coordinates, eq. (98) (m)."""
    th1, th2 = q1
    d1, d2, a, _ = geometry
    return (d1 * math.cos(th1) + d2 * math.cos(th1 + th2) + a,
            d1 * math.sin(th1) + d2 * math.sin(th1 + th2))


def object_position(q2: float, geometry: CoopGeometry = CoopGeometry()) -> tuple[float, float]:
    """Object frame origin in world coordinates, eq. (100) (m)."""
    return (float(q2), geometry.b)


def tip_in_object(q1: Vec, q2: float, geometry: CoopGeometry = CoopGeometry()
                  ) -> tuple[float, float]:
    """Tip position expressed in the object frame ``(x_co, y_co)``, eq. (99) (m)."""
    xc, yc = tip_position(q1, geometry)
    return (xc - q2, yc - geometry.b)


def constraint(q1: Vec, q2: float, geometry: CoopGeometry = CoopGeometry()) -> float:
    """Constraint ``Phi(r_co) = x_co - y_co``, eq. (101) (m); zero on the constraint."""
    xco, yco = tip_in_object(q1, q2, geometry)
    return xco - yco


def object_from_arm(q1: Vec, geometry: CoopGeometry = CoopGeometry()) -> float:
    """Object coordinate on the constraint, ``q2(q^1)``, eq. (109) (m)."""
    th1, th2 = q1
    d1, d2, a, b = geometry
    c1, s1 = math.cos(th1), math.sin(th1)
    c12, s12 = math.cos(th1 + th2), math.sin(th1 + th2)
    return d1 * (c1 - s1) + d2 * (c12 - s12) + a + b


def ell(th1: float, th2: float, d1: float, d2: float) -> tuple[float, float, float, float, float, float]:
    """Third row of ``L`` (18) for section 4 and its pieces: ``(l1, l2, s1, c1, s12, c12)``,
    ``l2 = -d2 (s12 + c12)``, ``l1 = -d1 (s1 + c1) + l2`` (m/rad); angles in rad, lengths in m."""
    s1, c1 = math.sin(th1), math.cos(th1)
    s12, c12 = math.sin(th1 + th2), math.cos(th1 + th2)
    l2 = -d2 * (s12 + c12)
    return (-d1 * (s1 + c1) + l2, l2, s1, c1, s12, c12)


def object_rates(q1: Vec, qd1: Vec, qdd1: Vec, geometry: CoopGeometry = CoopGeometry()
                 ) -> tuple[float, float]:
    """Object velocity and acceleration on the constraint, eqs. (18)-(19), third row.

    ``x' = L3 q1'``, ``x'' = L3 q1'' + L3' q1'`` with ``L3`` the third row of ``L``.

    Returns
    -------
    (float, float)
        ``x'`` (m/s) and ``x''`` (m/s^2).
    """
    th1, th2 = q1
    w1, w2 = qd1
    a1, a2 = qdd1
    d1, d2 = geometry.d1, geometry.d2
    l1, l2, s1, c1, s12, c12 = ell(th1, th2, d1, d2)
    w12 = w1 + w2
    kappa = d1 * (s1 - c1) * w1 * w1 + d2 * (s12 - c12) * w12 * w12
    return (l1 * w1 + l2 * w2, l1 * a1 + l2 * a2 + kappa)


def contact_normal() -> np.ndarray:
    """Unit contact normal ``n_c = n_co = [1, -1]^T / sqrt(2)``, eq. (12) with (101).

    ``R_A = A = I`` in the planar example, so ``n_c = (dPhi/dr_co)^T / ||dPhi/dr_co||``.
    """
    return np.array([_INV_SQRT2, -_INV_SQRT2])


def arm_jacobian(q1: Vec, geometry: CoopGeometry = CoopGeometry()) -> np.ndarray:
    """Tip Jacobian ``J1(q1)`` of manipulator 1 (2x2, m/rad), section 4."""
    th1, th2 = q1
    d1, d2 = geometry.d1, geometry.d2
    s1, c1 = math.sin(th1), math.cos(th1)
    s12, c12 = math.sin(th1 + th2), math.cos(th1 + th2)
    return np.array([[-d1 * s1 - d2 * s12, -d2 * s12],
                     [d1 * c1 + d2 * c12, d2 * c12]])


def jacobian(q1: Vec, geometry: CoopGeometry = CoopGeometry()) -> np.ndarray:
    """Combined Jacobian ``J = [J1, -A J2]`` of (16) with ``A = I``, ``J2 = [1, 0]^T`` (2x3)."""
    J = np.zeros((2, 3))
    J[:, :2] = arm_jacobian(q1, geometry)
    J[0, 2] = -1.0
    return J


def L_matrix(q1: Vec, geometry: CoopGeometry = CoopGeometry()) -> np.ndarray:
    """``L(q^1) = dq/dq^1`` (3x2), eq. (18) for the example of section 4.

    Rows 1-2 are the identity (108); row 3 is the gradient of (109),
    ``[-d1 (s1 + c1) - d2 (s12 + c12), -d2 (s12 + c12)]`` (m/rad).
    """
    th1, th2 = q1
    l1, l2, *_ = ell(th1, th2, geometry.d1, geometry.d2)
    return np.array([[1.0, 0.0], [0.0, 1.0], [l1, l2]])


def L_dot(q1: Vec, qd1: Vec, geometry: CoopGeometry = CoopGeometry()) -> np.ndarray:
    """Time derivative ``L'(q^1)`` (3x2), eq. (19), section 4.

    Row 3: ``[d1 (s1 - c1) w1 + d2 (s12 - c12) w12, d2 (s12 - c12) w12]`` with
    ``w12 = theta1' + theta2'`` (m/s).
    """
    th1, th2 = q1
    w1, w2 = qd1
    d1, d2 = geometry.d1, geometry.d2
    s1, c1 = math.sin(th1), math.cos(th1)
    s12, c12 = math.sin(th1 + th2), math.cos(th1 + th2)
    k2 = d2 * (s12 - c12) * (w1 + w2)
    return np.array([[0.0, 0.0], [0.0, 0.0], [d1 * (s1 - c1) * w1 + k2, k2]])


def force_direction(q1: Vec, geometry: CoopGeometry = CoopGeometry()) -> np.ndarray:
    """Generalised direction of the contact force, ``j = J^1T(q^1) n_c`` (3,), eqs. (16), (20).

    Equals ``[L31, L32, -1] / sqrt(2)``, so ``L^T j = 0`` (property 1, eq. 27) holds
    identically.  Units: m.
    """
    return jacobian(q1, geometry).T @ contact_normal()


# ------------------------------------------------------------------------- dynamics
def arm_mass_matrix(q1: Vec, P: Vec) -> np.ndarray:
    """Inertia matrix ``M1(q1)`` of (110) in terms of ``P`` (kg m^2).

    ``M11 = p1 + 2 p2 c2``, ``M12 = M21 = p3 + p2 c2``, ``M22 = p3``.
    """
    c2 = math.cos(q1[1])
    p1, p2, p3 = P[0], P[1], P[2]
    m12 = p3 + p2 * c2
    return np.array([[p1 + 2.0 * p2 * c2, m12], [m12, p3]])


def arm_coriolis(q1: Vec, qd1: Vec, P: Vec) -> np.ndarray:
    """Coriolis/centrifugal matrix ``C1(q1, q1')`` of (110), Christoffel form (kg m^2/s).

    ``C1 = p2 s2 [[-theta2', -(theta1' + theta2')], [theta1', 0]]``.
    """
    h = P[1] * math.sin(q1[1])
    w1, w2 = qd1
    return np.array([[-h * w2, -h * (w1 + w2)], [h * w1, 0.0]])


def arm_gravity(q1: Vec, P: Vec) -> np.ndarray:
    """Gravity torques ``G1(q1) = [p4 c1 + p5 c12, p5 c12]`` of (110) (N m)."""
    th1, th2 = q1
    g12 = P[4] * math.cos(th1 + th2)
    return np.array([P[3] * math.cos(th1) + g12, g12])


def full_mass_matrix(q1: Vec, P: Vec, geometry: CoopGeometry = CoopGeometry()) -> np.ndarray:
    """``M(q) = blkdiag(M1(q1), M2)`` of (16) (3x3)."""
    M = np.zeros((3, 3))
    M[:2, :2] = arm_mass_matrix(q1, P)
    M[2, 2] = object_mass(P, geometry)
    return M


def full_coriolis(q1: Vec, qd1: Vec, P: Vec) -> np.ndarray:
    """``C(q, q') = blkdiag(C1, C2)`` of (16) with ``C2 = 0`` (3x3)."""
    C = np.zeros((3, 3))
    C[:2, :2] = arm_coriolis(q1, qd1, P)
    return C


def full_gravity(q1: Vec, P: Vec) -> np.ndarray:
    """``G(q) = [G1(q1); G2]`` of (16) with ``G2 = 0`` (object moves horizontally) (3,)."""
    G = np.zeros(3)
    G[:2] = arm_gravity(q1, P)
    return G


class ReducedModel(NamedTuple):
    """Terms of the reduced model (20)/(112) and of properties 2-3.

    Attributes
    ----------
    M1 : ndarray (3, 2)
        ``M^1 = M L``.
    C1 : ndarray (3, 2)
        ``C^1 = M L' + C L`` (the paper prints ``M (L' + C L)``, a misprint).
    G1 : ndarray (3,)
        ``G^1 = G(q(q^1))``.
    ML : ndarray (2, 2)
        ``M_L = L^T M^1`` (property 2), symmetric positive definite.
    CL : ndarray (2, 2)
        ``C_L = L^T C^1`` (property 3).
    L : ndarray (3, 2)
    Ld : ndarray (3, 2)
    j : ndarray (3,)
        ``J^1T n_c``.
    """

    M1: np.ndarray
    C1: np.ndarray
    G1: np.ndarray
    ML: np.ndarray
    CL: np.ndarray
    L: np.ndarray
    Ld: np.ndarray
    j: np.ndarray


def reduced_model(q1: Vec, qd1: Vec, P: Vec, geometry: CoopGeometry = CoopGeometry()
                  ) -> ReducedModel:
    """Matrices of the reduced-order model (20) = (112) (reference implementation, numpy)."""
    M = full_mass_matrix(q1, P, geometry)
    C = full_coriolis(q1, qd1, P)
    L = L_matrix(q1, geometry)
    Ld = L_dot(q1, qd1, geometry)
    M1 = M @ L
    C1 = M @ Ld + C @ L
    return ReducedModel(M1, C1, full_gravity(q1, P), L.T @ M1, L.T @ C1, L, Ld,
                        force_direction(q1, geometry))


def regressor(q1: Vec, qd1: Vec, qdr: Vec, qddr: Vec) -> np.ndarray:
    """Regressor ``Psi(q^1, q^1', q_r', q_r'')`` of section 4 (3x7), property 4 (28).

    ``Psi P = M^1(q^1) q_r'' + C^1(q^1, q^1') q_r' + G^1(q^1)``.  The printed matrix
    has two misprints, corrected here: entry (1,1) is ``q_r1''`` (printed
    ``theta1''``) and the last term of ``Psi36`` is ``-(s1 + c1) q_r1''`` (printed with
    ``q_r1'``).  The regressor does not depend on the link lengths.

    Parameters
    ----------
    q1 : (theta1, theta2) (rad)
    qd1 : actual joint rates (rad/s), the velocity inside ``C^1``
    qdr : reference rates ``q_r'`` (rad/s) multiplied by ``C^1``
    qddr : reference accelerations ``q_r''`` (rad/s^2) multiplied by ``M^1``

    Returns
    -------
    ndarray, shape (3, 7)
    """
    th1, th2 = q1
    w1, w2 = qd1
    v1, v2 = qdr
    a1, a2 = qddr
    s1, c1 = math.sin(th1), math.cos(th1)
    s2, c2 = math.sin(th2), math.cos(th2)
    s12, c12 = math.sin(th1 + th2), math.cos(th1 + th2)
    w12 = w1 + w2
    a12 = a1 + a2
    return np.array([
        [a1, 2.0 * c2 * a1 + c2 * a2 - s2 * w12 * v2 - s2 * w2 * v1, a2, c1, c12, 0.0, 0.0],
        [0.0, c2 * a1 + s2 * w1 * v1, a12, 0.0, c12, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0,
         (s1 - c1) * w1 * v1 - (s1 + c1) * a1,
         (s12 - c12) * w12 * (v1 + v2) - (s12 + c12) * a12],
    ])


def constrained_dynamics(q1: Vec, qd1: Vec, tau: Vec, P: Vec,
                         geometry: CoopGeometry = CoopGeometry()
                         ) -> tuple[float, float, float]:
    """Joint accelerations and contact force from the three equations of (112).

    Solves ``M^1 q^1'' - J^1T n_c lambda = tau - C^1 q^1' - G^1`` (three equations: two
    arm joints and the object) for ``(theta1'', theta2'', lambda)``.  Because
    ``L^T J^1T n_c = 0`` (property 1) the system splits exactly into
    ``M_L q^1'' = L^T (tau - C^1 q^1' - G^1)`` (2x2, positive definite) and the object
    row (111), ``lambda = sqrt(2) (tau2 - M2 x'')``.  Scalar arithmetic only: this is the
    plant's right-hand side.

    Parameters
    ----------
    q1, qd1 : joint angles (rad) and rates (rad/s) of manipulator 1
    tau : (tau11, tau12, tau2): joint torques of manipulator 1 (N m) and force of
        manipulator 2 (N)
    P : true parameter vector (7,)
    geometry : CoopGeometry

    Returns
    -------
    (theta1'', theta2'', lambda) : (rad/s^2, rad/s^2, N)
    """
    th1, th2 = q1
    w1, w2 = qd1
    t1, t2, f = tau
    d1, d2 = geometry.d1, geometry.d2
    p1, p2, p3, p4, p5, p6 = P[0], P[1], P[2], P[3], P[4], P[5]
    m2o = p6 / d1
    s2, c2 = math.sin(th2), math.cos(th2)
    l1, l2, s1, c1, s12, c12 = ell(th1, th2, d1, d2)
    w12 = w1 + w2
    h = p2 * s2
    # rhs = tau - C q' - G   (arm rows), and object row contribution of L' q'
    g12 = p5 * c12
    f1 = t1 + h * (2.0 * w1 * w2 + w2 * w2) - p4 * c1 - g12
    f2 = t2 - h * w1 * w1 - g12
    kappa = d1 * (s1 - c1) * w1 * w1 + d2 * (s12 - c12) * w12 * w12   # L3' q'
    f3 = f - m2o * kappa
    # M_L = M1 + M2 l l^T ; L^T rhs = f12 + l f3
    m12 = p3 + p2 * c2
    a11 = p1 + 2.0 * p2 * c2 + m2o * l1 * l1
    a12 = m12 + m2o * l1 * l2
    a22 = p3 + m2o * l2 * l2
    b1 = f1 + l1 * f3
    b2 = f2 + l2 * f3
    det = a11 * a22 - a12 * a12
    qdd1 = (a22 * b1 - a12 * b2) / det
    qdd2 = (a11 * b2 - a12 * b1) / det
    xdd = l1 * qdd1 + l2 * qdd2 + kappa
    lam = _SQRT2 * (f - m2o * xdd)
    return qdd1, qdd2, lam


def _phi_gradient_and_curvature(q1: Vec, qd: Vec, geometry: CoopGeometry
                                ) -> tuple[np.ndarray, float]:
    """Gradient ``dPhi/dq`` (3,) of (101) as a function of q = (theta1, theta2, x), and
    ``q'^T (d^2 Phi/dq^2) q'`` -- derived from (98)-(101) directly, not from L or J."""
    th1, th2 = q1
    w1, w2 = qd[0], qd[1]
    d1, d2 = geometry.d1, geometry.d2
    s1, c1 = math.sin(th1), math.cos(th1)
    s12, c12 = math.sin(th1 + th2), math.cos(th1 + th2)
    # Phi = d1 c1 + d2 c12 + a - x - d1 s1 - d2 s12 + b
    g1 = -d1 * s1 - d2 * s12 - d1 * c1 - d2 * c12
    g2 = -d2 * s12 - d2 * c12
    grad = np.array([g1, g2, -1.0])
    # second derivative along q': d/dt of g . q'  minus g . q''
    w12 = w1 + w2
    curv = d1 * (-c1 + s1) * w1 * w1 + d2 * (-c12 + s12) * w12 * w12
    return grad, curv


def constrained_dynamics_full(q: Vec, qd: Vec, tau: Vec, P: Vec,
                              geometry: CoopGeometry = CoopGeometry(), *,
                              alpha: float = 0.0, beta: float = 0.0
                              ) -> tuple[np.ndarray, float]:
    """Constrained motion in full coordinates ``q = (theta1, theta2, x)``: KKT solve.

    Solves (16) with the constraint at acceleration level,

    ``[[M, -grad^T/sqrt(2)], [grad, 0]] [q''; lambda] = [tau - C q' - G; -q'^T H q' - 2 alpha Phi' - beta^2 Phi]``

    where ``grad = dPhi/dq`` of (101) and ``H`` its Hessian (so ``J^T n_c = grad^T/sqrt(2)``).
    ``alpha, beta`` (1/s) are Baumgarte stabilisation gains (0: none).  This is an
    independent cross-check of :func:`constrained_dynamics` and the route a
    full-coordinate plant would use.

    Returns
    -------
    (q'', lambda) : ndarray (3,) (rad/s^2, rad/s^2, m/s^2), float (N)
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    q1, qd1 = q[:2], qd[:2]
    grad, curv = _phi_gradient_and_curvature(q1, qd, geometry)
    M = full_mass_matrix(q1, P, geometry)
    rhs_dyn = np.asarray(tau, dtype=float) - full_coriolis(q1, qd1, P) @ qd - full_gravity(q1, P)
    phi = constraint(q1, q[2], geometry)
    phid = float(grad @ qd)
    K = np.zeros((4, 4))
    K[:3, :3] = M
    K[:3, 3] = -grad * _INV_SQRT2
    K[3, :3] = grad
    rhs = np.concatenate([rhs_dyn, [-curv - 2.0 * alpha * phid - beta * beta * phi]])
    sol = np.linalg.solve(K, rhs)
    return sol[:3], float(sol[3])


def dynamics_residual(q1: Vec, qd1: Vec, qdd1: Vec, lam: float, tau: Vec, P: Vec,
                      geometry: CoopGeometry = CoopGeometry()) -> np.ndarray:
    """Residual of the unreduced equations (16) = (110)-(111) along the constraint.

    ``M q'' + C q' + G - tau - J^T n_c lambda`` with ``q'' = L q^1'' + L' q^1'`` (19).

    Returns
    -------
    ndarray (3,)
        N m, N m, N.
    """
    qd1 = np.asarray(qd1, dtype=float)
    qdd1 = np.asarray(qdd1, dtype=float)
    L = L_matrix(q1, geometry)
    qd = L @ qd1
    qdd = L @ qdd1 + L_dot(q1, qd1, geometry) @ qd1
    return (full_mass_matrix(q1, P, geometry) @ qdd + full_coriolis(q1, qd1, P) @ qd
            + full_gravity(q1, P) - np.asarray(tau, dtype=float)
            - force_direction(q1, geometry) * lam)


def constraint_residuals(q1: Vec, qd1: Vec, qdd1: Vec, x: float, xd: float, xdd: float,
                         geometry: CoopGeometry = CoopGeometry()) -> tuple[float, float, float]:
    """Constraint (101) and its first two time derivatives for a full state.

    Parameters
    ----------
    q1, qd1, qdd1 : arm angles, rates, accelerations (rad, rad/s, rad/s^2)
    x, xd, xdd : object position, velocity, acceleration (m, m/s, m/s^2)

    Returns
    -------
    (Phi, Phi', Phi'') : (m, m/s, m/s^2)
    """
    grad, curv = _phi_gradient_and_curvature(q1, (qd1[0], qd1[1], xd), geometry)
    phi = constraint(q1, x, geometry)
    phid = grad[0] * qd1[0] + grad[1] * qd1[1] - xd
    phidd = grad[0] * qdd1[0] + grad[1] * qdd1[1] - xdd + curv
    return phi, float(phid), float(phidd)


def mechanical_energy(q1: Vec, qd1: Vec, P: Vec, geometry: CoopGeometry = CoopGeometry()
                      ) -> float:
    """Kinetic plus potential energy on the constraint (J).

    ``T = 1/2 q^1'^T M_L q^1'`` (property 2), ``U = p4 s1 + p5 s12`` (so that
    ``dU/dq1 = G1``).  With frictionless contact, ``dE/dt = tau . q'`` (the contact
    force does no work by property 1).
    """
    th1, th2 = q1
    w = np.asarray(qd1, dtype=float)
    L = L_matrix(q1, geometry)
    ML = L.T @ full_mass_matrix(q1, P, geometry) @ L
    return float(0.5 * w @ ML @ w + P[3] * math.sin(th1) + P[4] * math.sin(th1 + th2))


def check_consistent_state(q1: Vec, qd1: Vec, x: float, xd: float,
                           geometry: CoopGeometry = CoopGeometry(), *,
                           atol_position: float = 1e-9, atol_velocity: float = 1e-9) -> None:
    """Reject an initial state off the constraint (101) or its velocity level (26).

    Raises
    ------
    InconsistentStateError
        With ``Phi`` and ``Phi'`` found, the tolerances, and the object position and
        velocity the constraint would require.
    """
    phi = constraint(q1, x, geometry)
    x_req = object_from_arm(q1, geometry)
    l1, l2, *_ = ell(q1[0], q1[1], geometry.d1, geometry.d2)
    xd_req = l1 * qd1[0] + l2 * qd1[1]
    problems = []
    if not abs(phi) <= atol_position:
        problems.append(f"Phi = x_co - y_co = {phi:.3e} m (|Phi| <= {atol_position:g} expected); "
                        f"x = {x!r} m but (109) requires x = {x_req!r} m")
    if not abs(xd - xd_req) <= atol_velocity:
        problems.append(f"Phi' = {xd_req - xd:.3e} m/s (<= {atol_velocity:g} expected); "
                        f"x' = {xd!r} m/s but L q1' requires x' = {xd_req!r} m/s")
    if problems:
        raise InconsistentStateError(
            f"initial state q1 = ({q1[0]!r}, {q1[1]!r}) rad is off the constraint (101): "
            + "; ".join(problems))


def plant_derivative(state: Vec, tau: Vec, P: Vec, geometry: CoopGeometry = CoopGeometry()
                     ) -> tuple[float, float, float, float]:
    """Time derivative of the plant state ``(theta1, theta2, theta1', theta2')`` under
    ``tau`` (independent coordinates, (112) solved by :func:`constrained_dynamics`)."""
    a1, a2, _ = constrained_dynamics((state[0], state[1]), (state[2], state[3]), tau, P,
                                     geometry)
    return (state[2], state[3], a1, a2)


def plant_rk4_step(state: Vec, h: float, tau: Vec, P: Vec,
                   geometry: CoopGeometry = CoopGeometry()) -> tuple[float, float, float, float]:
    """One classical RK4 step of length ``h`` (s) of the plant with ``tau`` held constant.

    Returns
    -------
    tuple of 4 floats
        ``(theta1, theta2, theta1', theta2')`` at ``t + h`` (rad, rad/s).
    """
    x0, x1, x2, x3 = state
    k1 = plant_derivative((x0, x1, x2, x3), tau, P, geometry)
    hh = 0.5 * h
    k2 = plant_derivative((x0 + hh * k1[0], x1 + hh * k1[1], x2 + hh * k1[2], x3 + hh * k1[3]),
                          tau, P, geometry)
    k3 = plant_derivative((x0 + hh * k2[0], x1 + hh * k2[1], x2 + hh * k2[2], x3 + hh * k2[3]),
                          tau, P, geometry)
    k4 = plant_derivative((x0 + h * k3[0], x1 + h * k3[1], x2 + h * k3[2], x3 + h * k3[3]),
                          tau, P, geometry)
    h6 = h / 6.0
    return tuple(x + h6 * (a + 2.0 * b + 2.0 * c + d)
                 for x, a, b, c, d in zip((x0, x1, x2, x3), k1, k2, k3, k4))
