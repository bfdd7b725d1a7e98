"""Planar two-link kinematics and the elliptical task-space path of Fotouhi 1999, eq. (36).

Tip position ``y = l1 cos φ1 + l2 cos(φ1+φ2)``, ``z = l1 sin φ1 + l2 sin(φ1+φ2)``.
The inverse kinematics is the paper's closed form (section 4.1) with ``atan2`` for α and a
selectable elbow branch; joint rates and accelerations are exact, through the Jacobian:
``φ̇ = J⁻¹ ṗ`` and ``φ̈ = J⁻¹ (p̈ − J̇ φ̇)``.
"""
from __future__ import annotations

import math

from ._errors import ModelDomainError


def forward_kinematics(phi1: float, phi2: float, l1: float, l2: float) -> tuple:
    """Tip position (y, z) in m."""
    return (l1 * math.cos(phi1) + l2 * math.cos(phi1 + phi2),
            l1 * math.sin(phi1) + l2 * math.sin(phi1 + phi2))


def jacobian(phi1: float, phi2: float, l1: float, l2: float) -> tuple:
    """Tip Jacobian ∂(y, z)/∂(φ1, φ2) as ``((j11, j12), (j21, j22))`` in m/rad."""
    s1, c1 = math.sin(phi1), math.cos(phi1)
    s12, c12 = math.sin(phi1 + phi2), math.cos(phi1 + phi2)
    return ((-l1 * s1 - l2 * s12, -l2 * s12), (l1 * c1 + l2 * c12, l2 * c12))


def tip_velocity(phi1: float, phi2: float, dphi1: float, dphi2: float, l1: float,
                 l2: float) -> tuple:
    """Tip velocity (m/s) = J φ̇."""
    (a, b), (c, d) = jacobian(phi1, phi2, l1, l2)
    return a * dphi1 + b * dphi2, c * dphi1 + d * dphi2


def reach(l1: float, l2: float) -> tuple:
    """Inner and outer radius of the annular workspace (m)."""
    return abs(l1 - l2), l1 + l2


def inverse_kinematics(y: float, z: float, l1: float, l2: float, elbow: int = 1) -> tuple:
    """Joint angles (rad) that put the tip at (y, z), Fotouhi section 4.1.

    ``elbow = +1`` gives φ2 = acos(...) ≥ 0 and φ1 = α − χ as printed in the paper;
    ``elbow = -1`` the mirrored branch φ2 ≤ 0, φ1 = α + χ.
    Raises ModelDomainError when (y, z) is outside the reach.
    """
    r2 = y * y + z * z
    r = math.sqrt(r2)
    lo, hi = reach(l1, l2)
    if not (lo <= r <= hi) or r == 0.0:
        raise ModelDomainError(
            f"point (y, z) = ({y:.6g}, {z:.6g}) m is at distance {r:.6g} m from the shoulder; "
            f"the reach is [{lo:.6g}, {hi:.6g}] m")
    c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    cchi = (r2 + l1 * l1 - l2 * l2) / (2.0 * l1 * r)
    phi2 = math.acos(min(1.0, max(-1.0, c2)))
    chi = math.acos(min(1.0, max(-1.0, cchi)))
    alpha = math.atan2(z, y)
    if elbow >= 0:
        return alpha - chi, phi2
    return alpha + chi, -phi2


def joint_trajectory(y: float, z: float, dy: float, dz: float, ddy: float, ddz: float,
                     l1: float, l2: float, elbow: int = 1,
                     min_abs_det: float = 1e-9) -> tuple:
    """Exact joint-space φ, φ̇, φ̈ for a tip motion (y, z, ẏ, ż, ÿ, z̈).

    Returns ``(phi1, phi2, dphi1, dphi2, ddphi1, ddphi2)``. Raises ModelDomainError
    near a singular configuration (|det J| = l1 l2 |sin φ2| < ``min_abs_det``).
    """
    phi1, phi2 = inverse_kinematics(y, z, l1, l2, elbow)
    (a, b), (c, d) = jacobian(phi1, phi2, l1, l2)
    det = a * d - b * c
    if abs(det) < min_abs_det:
        raise ModelDomainError(
            f"point (y, z) = ({y:.6g}, {z:.6g}) m is at a singular configuration "
            f"(det J = {det:.3g} m^2, elbow angle {phi2:.6g} rad)")
    return (phi1, phi2) + joint_rates(phi1, phi2, ((a, b), (c, d)), det, dy, dz, ddy, ddz, l1, l2)


def joint_rates(phi1: float, phi2: float, jac: tuple, det: float, dy: float, dz: float, ddy: float,
                ddz: float, l1: float, l2: float) -> tuple:
    """Joint rates and accelerations of a tip motion at a regular configuration.

    ``φ̇ = J⁻¹ (ẏ, ż)``, ``φ̈ = J⁻¹ ((ÿ, z̈) − J̇ φ̇)`` with ``jac`` = J at (φ1, φ2) (rad)
    and ``det`` = det J (m², nonzero); pure arithmetic, so :mod:`vectorised` runs this very
    code on arrays. Returns ``(dphi1, dphi2, ddphi1, ddphi2)`` (rad/s, rad/s²).
    """
    (a, b), (c, d) = jac
    dphi1 = (d * dy - b * dz) / det
    dphi2 = (a * dz - c * dy) / det
    # J̇ φ̇, from differentiating the Jacobian entries
    s1, c1 = math.sin(phi1), math.cos(phi1)
    s12, c12 = math.sin(phi1 + phi2), math.cos(phi1 + phi2)
    w12 = dphi1 + dphi2
    jd_y = -l1 * c1 * dphi1 * dphi1 - l2 * c12 * w12 * w12
    jd_z = -l1 * s1 * dphi1 * dphi1 - l2 * s12 * w12 * w12
    ry = ddy - jd_y
    rz = ddz - jd_z
    return dphi1, dphi2, (d * ry - b * rz) / det, (a * rz - c * ry) / det


def ellipse(t: float, y0: float, z0: float, a: float, b: float, theta: float,
            omega: float) -> tuple:
    """Point of the ellipse of eq. (36) and its first two time derivatives.

    ``theta`` in rad, ``omega`` in rad/s. Returns ``(y, z, ẏ, ż, ÿ, z̈)`` in m, m/s, m/s2.
    """
    wt = omega * t
    cw, sw = math.cos(wt), math.sin(wt)
    ct, st = math.cos(theta), math.sin(theta)
    y1, z1 = a * cw, b * sw
    dy1, dz1 = -a * omega * sw, b * omega * cw
    w2 = omega * omega
    ddy1, ddz1 = -w2 * y1, -w2 * z1
    return (y0 + y1 * ct - z1 * st, z0 + y1 * st + z1 * ct,
            dy1 * ct - dz1 * st, dy1 * st + dz1 * ct,
            ddy1 * ct - ddz1 * st, ddy1 * st + ddz1 * ct)


def ellipse_joint_trajectory(t: float, y0: float, z0: float, a: float, b: float, theta: float,
                             omega: float, l1: float, l2: float, elbow: int = 1) -> tuple:
    """Desired ``(phi1, phi2, dphi1, dphi2, ddphi1, ddphi2, y, z)`` at time t (s)."""
    y, z, dy, dz, ddy, ddz = ellipse(t, y0, z0, a, b, theta, omega)
    try:
        q = joint_trajectory(y, z, dy, dz, ddy, ddz, l1, l2, elbow)
    except ModelDomainError as exc:
        raise ModelDomainError(f"at t = {t:.6g} s: {exc}") from None
    return q + (y, z)


def check_ellipse_reachable(y0: float, z0: float, a: float, b: float, theta: float,
                            l1: float, l2: float, *, omega: float = 1.0, samples: int = 4096,
                            margin: float = 1e-6) -> None:
    """Raise ModelDomainError naming the first sampled point of the ellipse outside the reach.

    The distance of the ellipse from the shoulder is checked at ``samples`` points of one
    period, plus the extremes between them (each sampled local extremum near a boundary refined
    by golden-section search to ~1e-12 of a sample interval), with
    ``margin`` (m) kept from both workspace boundaries so joint rates stay finite.
    The reported time uses ``omega`` (rad/s).
    """
    lo, hi = reach(l1, l2)
    if a < 0 or b < 0:
        raise ModelDomainError(f"ellipse semi-axes must be >= 0, got a = {a}, b = {b}")
    period = 2.0 * math.pi / omega if omega != 0.0 else 0.0
    n = samples if omega != 0.0 else 1

    def distance(t):
        y, z = ellipse(t, y0, z0, a, b, theta, omega)[:2]
        return math.hypot(y, z), y, z

    def check(t, r, y, z):
        if r < lo + margin or r > hi - margin:
            raise ModelDomainError(
                f"the ellipse leaves the workspace at t = {t:.6g} s: point (y, z) = "
                f"({y:.6g}, {z:.6g}) m is at distance {r:.6g} m from the shoulder, outside the "
                f"reach [{lo:.6g}, {hi:.6g}] m (margin {margin:g} m)")

    rs = []
    for i in range(n):
        t = period * i / n
        r, y, z = distance(t)
        check(t, r, y, z)
        rs.append(r)
    # the extremes between the samples: each sampled local extremum of r close enough to a
    # boundary for the gap to matter is refined over its two neighbouring intervals (golden
    # section). |dr/dt| <= max(a, b) |omega|, so over those intervals r moves by at most
    # max(a, b) 4 pi / n from the sample: farther from the band than that, nothing to refine
    reach_between = max(a, b) * 4.0 * math.pi / n
    for i in range(n if n > 2 else 0):
        prev, here, nxt = rs[i - 1], rs[i], rs[(i + 1) % n]
        for sign, bound in ((1.0, hi - margin), (-1.0, lo + margin)):
            if (sign * here >= sign * prev and sign * here >= sign * nxt
                    and abs(bound - here) <= reach_between):
                t = _golden_extremum(lambda t, sign=sign: sign * distance(t)[0],
                                     period * (i - 1) / n, period * (i + 1) / n) % period
                check(t, *distance(t))


def _golden_extremum(f, a: float, b: float, iterations: int = 60) -> float:
    """Where ``f`` is largest on [a, b] (golden-section search, ``f`` unimodal there)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iterations):
        if fc >= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return c if fc >= fd else d
