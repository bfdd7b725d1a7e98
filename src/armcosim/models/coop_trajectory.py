"""Desired trajectories of Ge, Huang & Lee (2000), section 4, and the inverse kinematics.

* Object path (114): ``x_o(t) = c_o + A_o sin(w_o t + phi_o)`` with the paper's
  ``c_o = 0.1, A_o = -0.1, w_o = 4, phi_o = 12`` (``x_o = (1 - sin(4t + 12)) / 10``).
* Tip path on the object (113): ``x_co(t) = y_co(t) = A_co cos(w_co t + phi_co)`` with
  ``A_co = -1/12, w_co = 1, phi_co = 2``; it lies on the line (101) by construction.
* Desired contact force ``lambda_d = 2 N``.
* Joint-space ``q_d^1, q_d^1', q_d^1''`` from the inverse kinematics (102)-(107) of the
  tip point ``x_c = x_o + x_co``, ``y_c = b + y_co`` with exact derivatives
  (``q' = J1^-1 p'``, ``q'' = J1^-1 (p'' - J1' q')``), no finite differences.

Printed (107) swaps ``x_c - a`` and ``y_c``; the correct
``c1 = ((d1 + d2 c2)(x_c - a) + d2 s2 y_c) / r^2`` is used (see docs/paper-notes.md (Ge 2000)).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .coop import CoopGeometry, CoopModelError

__all__ = ["UnreachablePathError", "CoopPath", "object_path", "tip_path_on_object",
           "desired_tip", "inverse_kinematics", "inverse_kinematics_rates",
           "JointTrajectory", "desired_joint_trajectory", "ReachReport", "path_reach_report"]


class UnreachablePathError(CoopModelError):
    """A desired tip point lies outside the workspace of manipulator 1 (or on its
    singular boundary, where the joint rates of the inverse kinematics do not exist).

    Attributes
    ----------
    time : float or None
        Time (s) at which the path leaves the workspace.
    point : (float, float)
        The tip point ``(x_c, y_c)`` in world coordinates (m).
    distance : float
        Its distance from the arm base ``(a, 0)`` (m).
    reach : (float, float)
        The reachable annulus ``(|d1 - d2|, d1 + d2)`` (m), shrunk by the singularity margin.
    """

    def __init__(self, *, time: float | None, point: tuple[float, float], distance: float,
                 reach: tuple[float, float], margin: float):
        self.time = time
        self.point = point
        self.distance = distance
        self.reach = reach
        self.margin = margin
        when = "" if time is None else f"t = {time:.6g} s: "
        super().__init__(
            f"{when}desired tip point (x_c, y_c) = ({point[0]:.6g}, {point[1]:.6g}) m is at "
            f"distance {distance:.6g} m from the base of manipulator 1; the reach is "
            f"[{reach[0]:.6g}, {reach[1]:.6g}] m (|d1 - d2|, d1 + d2) and points within "
            f"|sin theta2| < {margin:g} of its boundary are singular")


class CoopPath(NamedTuple):
    """Desired motion of section 4 (defaults: the paper's numbers).

    Attributes
    ----------
    obj_offset, obj_amplitude : float
        ``c_o``, ``A_o`` of the object path (114) (m).
    obj_omega, obj_phase : float
        ``w_o`` (rad/s), ``phi_o`` (rad) of (114).
    tip_amplitude : float
        ``A_co`` of the tip path on the object (113) (m).
    tip_omega, tip_phase : float
        ``w_co`` (rad/s), ``phi_co`` (rad) of (113).
    lambda_d : float
        Desired contact force (N).
    elbow : float
        Sign of ``s2`` in (105): +1 or -1.
    """

    obj_offset: float = 0.1
    obj_amplitude: float = -0.1
    obj_omega: float = 4.0
    obj_phase: float = 12.0
    tip_amplitude: float = -1.0 / 12.0
    tip_omega: float = 1.0
    tip_phase: float = 2.0
    lambda_d: float = 2.0
    elbow: float = 1.0


def object_path(t: float, path: CoopPath = CoopPath()) -> tuple[float, float, float]:
    """Desired object position, velocity, acceleration, eq. (114) (m, m/s, m/s^2)."""
    ph = path.obj_omega * t + path.obj_phase
    s, c = math.sin(ph), math.cos(ph)
    A, w = path.obj_amplitude, path.obj_omega
    return (path.obj_offset + A * s, A * w * c, -A * w * w * s)


def tip_path_on_object(t: float, path: CoopPath = CoopPath()) -> tuple[float, float, float]:
    """Desired ``x_co = y_co`` and its two derivatives, eq. (113) (m, m/s, m/s^2)."""
    ph = path.tip_omega * t + path.tip_phase
    s, c = math.sin(ph), math.cos(ph)
    A, w = path.tip_amplitude, path.tip_omega
    return (A * c, -A * w * s, -A * w * w * c)


def desired_tip(t: float, path: CoopPath = CoopPath(), geometry: CoopGeometry = CoopGeometry()
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Desired tip position in world coordinates and its derivatives, (1) with (113)-(114).

    ``x_c = x_o + x_co``, ``y_c = b + y_co``.

    Returns
    -------
    (p, p', p'') : three ndarray (2,) (m, m/s, m/s^2)
    """
    xo, xod, xodd = object_path(t, path)
    xco, xcod, xcodd = tip_path_on_object(t, path)
    return (np.array([xo + xco, geometry.b + xco]), np.array([xod + xcod, xcod]),
            np.array([xodd + xcodd, xcodd]))


def _raise_unreachable(t, xc, yc, r, geometry, margin):
    d1, d2 = geometry.d1, geometry.d2
    raise UnreachablePathError(time=t, point=(xc, yc), distance=r,
                               reach=(abs(d1 - d2), d1 + d2), margin=margin)


def inverse_kinematics(xc: float, yc: float, geometry: CoopGeometry = CoopGeometry(), *,
                       elbow: float = 1.0, min_sin: float = 1e-6,
                       time: float | None = None) -> tuple[float, float]:
    """Joint angles placing the tip at ``(x_c, y_c)``, eqs. (102)-(107) (corrected).

    ``c2`` from (104); ``s2 = elbow * sqrt(1 - c2^2)`` (105); ``s1`` (106) and ``c1``
    (107, corrected) give ``theta1 = atan2(Y, X) - atan2(d2 s2, d1 + d2 c2)``
    (``X = x_c - a``, ``Y = y_c``), which is ``atan2(s1, c1)`` of (102) up to a multiple
    of 2 pi and continuous along paths with ``Y > 0`` (no wrapping to (-pi, pi]).

    Parameters
    ----------
    xc, yc : float
        Tip point in world coordinates (m).
    geometry : CoopGeometry
    elbow : {+1, -1}
        Branch of (105).
    min_sin : float
        Reject points with ``|s2| < min_sin`` (singular, joint rates undefined).
    time : float or None
        Time (s) to quote in the error message.

    Returns
    -------
    (theta1, theta2) : rad

    Raises
    ------
    UnreachablePathError
        If ``|c2| > 1`` or ``|s2| < min_sin``.
    """
    d1, d2 = geometry.d1, geometry.d2
    X, Y = xc - geometry.a, yc
    r2 = X * X + Y * Y
    c2 = (r2 - d1 * d1 - d2 * d2) / (2.0 * d1 * d2)
    s2sq = 1.0 - c2 * c2
    if not s2sq >= min_sin * min_sin:  # also catches NaN
        _raise_unreachable(time, xc, yc, math.sqrt(r2), geometry, min_sin)
    s2 = math.copysign(math.sqrt(s2sq), elbow)
    th2 = math.atan2(s2, c2)
    th1 = math.atan2(Y, X) - math.atan2(d2 * s2, d1 + d2 * c2)
    return th1, th2


def inverse_kinematics_rates(q1: Sequence[float], pd: Sequence[float], pdd: Sequence[float],
                             geometry: CoopGeometry = CoopGeometry()
                             ) -> tuple[np.ndarray, np.ndarray]:
    """Exact joint rates and accelerations for a tip velocity and acceleration.

    ``q' = J1^-1 p'`` and ``q'' = J1^-1 (p'' - J1'(q, q') q')`` with the analytic
    ``J1`` of section 4 (``det J1 = d1 d2 s2``).

    Returns
    -------
    (q', q'') : ndarray (2,) each (rad/s, rad/s^2)
    """
    th1, th2 = q1
    d1, d2 = geometry.d1, geometry.d2
    s1, c1 = math.sin(th1), math.cos(th1)
    s12, c12 = math.sin(th1 + th2), math.cos(th1 + th2)
    det = d1 * d2 * math.sin(th2)
    j11, j12 = -d1 * s1 - d2 * s12, -d2 * s12
    j21, j22 = d1 * c1 + d2 * c12, d2 * c12
    # inverse = [[j22, -j12], [-j21, j11]] / det
    u, v = pd
    w1 = (j22 * u - j12 * v) / det
    w2 = (-j21 * u + j11 * v) / det
    w12 = w1 + w2
    # p'' = J1 q'' + (J1' q'); J1' q' = [-d1 c1 w1^2 - d2 c12 w12^2, -d1 s1 w1^2 - d2 s12 w12^2]
    u2 = pdd[0] + d1 * c1 * w1 * w1 + d2 * c12 * w12 * w12
    v2 = pdd[1] + d1 * s1 * w1 * w1 + d2 * s12 * w12 * w12
    a1 = (j22 * u2 - j12 * v2) / det
    a2 = (-j21 * u2 + j11 * v2) / det
    return np.array([w1, w2]), np.array([a1, a2])


class JointTrajectory(NamedTuple):
    """Desired joint-space trajectory at one time.

    Attributes
    ----------
    q, qd, qdd : ndarray (2,)
        ``q_d^1`` (rad), ``q_d^1'`` (rad/s), ``q_d^1''`` (rad/s^2).
    tip : ndarray (2,)
        Desired tip point in world coordinates (m).
    tip_obj : float
        Desired ``x_co = y_co`` (m), (113).
    x, xd, xdd : float
        Desired object position, velocity, acceleration (114).
    lambda_d : float
        Desired contact force (N).
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tip: np.ndarray
    tip_obj: float
    x: float
    xd: float
    xdd: float
    lambda_d: float


def desired_joint_trajectory(t: float, path: CoopPath = CoopPath(),
                             geometry: CoopGeometry = CoopGeometry(), *,
                             min_sin: float = 1e-6) -> JointTrajectory:
    """Desired joint trajectory ``q_d^1(t)`` and derivatives, section 4 (102)-(107), (113)-(114).

    Raises
    ------
    UnreachablePathError
        If the tip point at ``t`` is outside the reach (message states time, point, reach).
    """
    xo, xod, xodd = object_path(t, path)
    xco, xcod, xcodd = tip_path_on_object(t, path)
    xc, yc = xo + xco, geometry.b + xco
    q = inverse_kinematics(xc, yc, geometry, elbow=path.elbow, min_sin=min_sin, time=t)
    qd, qdd = inverse_kinematics_rates(q, (xod + xcod, xcod), (xodd + xcodd, xcodd), geometry)
    return JointTrajectory(np.array(q), qd, qdd, np.array([xc, yc]), xco, xo, xod, xodd,
                           path.lambda_d)


class ReachReport(NamedTuple):
    """Where a path comes closest to the workspace boundary.

    Attributes
    ----------
    min_distance, max_distance : float
        Extremes of the tip's distance from the arm base over the grid (m).
    reach : (float, float)
        ``(|d1 - d2|, d1 + d2)`` (m).
    min_abs_sin : float
        Smallest ``|s2|`` over the grid (0 = singular).
    t_min_abs_sin : float
        Time where it occurs (s).
    """

    min_distance: float
    max_distance: float
    reach: tuple[float, float]
    min_abs_sin: float
    t_min_abs_sin: float


def path_reach_report(t_end: float, path: CoopPath = CoopPath(),
                      geometry: CoopGeometry = CoopGeometry(), *, n: int = 20001,
                      min_sin: float = 1e-3) -> ReachReport:
    """Check a path over ``[0, t_end]`` on ``n`` points; raise at the first bad point.

    Raises
    ------
    UnreachablePathError
        At the first grid time where the tip is out of reach or ``|s2| < min_sin``.
    """
    d1, d2 = geometry.d1, geometry.d2
    rmin, rmax, smin, tsmin = math.inf, 0.0, math.inf, 0.0
    for k in range(n):
        t = t_end * k / (n - 1)
        xo = object_path(t, path)[0]
        xco = tip_path_on_object(t, path)[0]
        xc, yc = xo + xco, geometry.b + xco
        X = xc - geometry.a
        r = math.hypot(X, yc)
        c2 = (r * r - d1 * d1 - d2 * d2) / (2.0 * d1 * d2)
        s = math.sqrt(max(0.0, 1.0 - c2 * c2)) if abs(c2) <= 1.0 else -1.0
        if not s >= min_sin:
            _raise_unreachable(t, xc, yc, r, geometry, min_sin)
        rmin, rmax = min(rmin, r), max(rmax, r)
        if s < smin:
            smin, tsmin = s, t
    return ReachReport(rmin, rmax, (abs(d1 - d2), d1 + d2), smin, tsmin)
