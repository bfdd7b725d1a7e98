"""Array versions of the scalar equations, for evaluating a whole time grid at once.

The scalar functions in :mod:`kinematics`, :mod:`tlrm` and :mod:`adaptive` run on Python
floats with :mod:`math` (they run inside the FMUs at every step). Where one of them is pure
arithmetic it is reused here unchanged, with :mod:`numpy` standing in for :mod:`math` and
for the helpers it calls (:func:`ellipse`, :func:`jacobian`, :func:`forward_kinematics`,
:func:`joint_rates`, :func:`mass_and_bias` with numpy's ``sign``, :func:`computed_torque`
are those very functions, re-bound): one text of each equation. Only the branches
(the reach and singularity checks, which name the first bad time here, clipping and
saturation) are written out with numpy's element-wise forms, checked against the scalar ones
in ``tests/unit/test_reference_fast.py``. :func:`adaptive.lumped_parameters`,
:func:`gains.tracking_norm` and :func:`adaptive.estimation_norm` take arrays as they are.

numpy's ``cos``/``sin``/``arccos``/``arctan2`` may differ from libm's by an ulp, so these agree
with the scalar functions to ~1e-15 relative, not bit for bit.
"""
from __future__ import annotations

import types

import numpy as np

from . import adaptive, kinematics, tlrm
from ._errors import ModelDomainError

_NUMPY_MATH = types.SimpleNamespace(cos=np.cos, sin=np.sin, sqrt=np.sqrt, exp=np.exp,
                                    acos=np.arccos, atan2=np.arctan2, hypot=np.hypot)


def _with_numpy(f, **names):
    """``f`` with ``math`` resolved to numpy's element-wise functions (same code object), and
    the global ``names`` it calls re-bound to their array versions."""
    g = types.FunctionType(f.__code__, {**f.__globals__, "math": _NUMPY_MATH, **names}, f.__name__,
                           f.__defaults__, f.__closure__)
    g.__doc__ = f.__doc__
    return g


ellipse = _with_numpy(kinematics.ellipse)
jacobian = _with_numpy(kinematics.jacobian)
forward_kinematics = _with_numpy(kinematics.forward_kinematics)
joint_rates = _with_numpy(kinematics.joint_rates)


def _first(mask, t) -> float:
    i = int(np.flatnonzero(mask)[0])
    return float(np.broadcast_to(t, mask.shape)[i])


def joint_trajectory(y, z, dy, dz, ddy, ddz, l1, l2, elbow=1, *, t=None, min_abs_det=1e-9):
    """:func:`kinematics.joint_trajectory` over arrays (``t`` only names the first bad time)."""
    r2 = y * y + z * z
    r = np.sqrt(r2)
    lo, hi = kinematics.reach(l1, l2)
    bad = ~((lo <= r) & (r <= hi)) | (r == 0.0)
    if np.any(bad):
        at = "" if t is None else f"at t = {_first(bad, t):.6g} s: "
        raise ModelDomainError(f"{at}a point of the path is outside the reach [{lo:.6g}, {hi:.6g}] m")
    c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    cchi = (r2 + l1 * l1 - l2 * l2) / (2.0 * l1 * r)
    phi2 = np.arccos(np.minimum(1.0, np.maximum(-1.0, c2)))
    chi = np.arccos(np.minimum(1.0, np.maximum(-1.0, cchi)))
    alpha = np.arctan2(z, y)
    if elbow >= 0:
        phi1 = alpha - chi
    else:
        phi1, phi2 = alpha + chi, -phi2
    jac = jacobian(phi1, phi2, l1, l2)
    (a, b), (c, d) = jac
    det = a * d - b * c
    if np.any(np.abs(det) < min_abs_det):
        at = "" if t is None else f"at t = {_first(np.abs(det) < min_abs_det, t):.6g} s: "
        raise ModelDomainError(f"{at}the path passes a singular configuration (|det J| < {min_abs_det:g} m^2)")
    return (phi1, phi2) + joint_rates(phi1, phi2, jac, det, dy, dz, ddy, ddz, l1, l2)


def ellipse_joint_trajectory(t, y0, z0, a, b, theta, omega, l1, l2, elbow=1) -> tuple:
    """:func:`kinematics.ellipse_joint_trajectory` at the times ``t`` (array)."""
    y, z, dy, dz, ddy, ddz = ellipse(t, y0, z0, a, b, theta, omega)
    return joint_trajectory(y, z, dy, dz, ddy, ddz, l1, l2, elbow, t=t) + (y, z)


#: :func:`tlrm.mass_and_bias` over arrays: its code, with ``sign`` numpy's.
mass_and_bias = _with_numpy(tlrm.mass_and_bias, sign=np.sign)


def forward_dynamics(phi1, phi2, dphi1, dphi2, tau1, tau2, p, g,
                     friction=(0.0, 0.0, 0.0, 0.0)) -> tuple:
    """:func:`tlrm.forward_dynamics` over arrays (raises if M is singular anywhere)."""
    m11, m12, m22, q1, q2 = mass_and_bias(phi1, phi2, dphi1, dphi2, p, g, friction)
    b1, b2 = tau1 - q1, tau2 - q2
    det = m11 * m22 - m12 * m12
    mm = m11 * m22
    if not np.all(det > 1e-14 * np.maximum(mm, 1.0)):
        raise ModelDomainError(f"inertia matrix is singular or indefinite (det = {float(np.min(det)):.3g})")
    return (m22 * b1 - m12 * b2) / det, (m11 * b2 - m12 * b1) / det


#: :func:`adaptive.computed_torque` over arrays (``theta`` entries arrays or floats): its code,
#: calling :func:`mass_and_bias` above.
computed_torque = _with_numpy(adaptive.computed_torque, mass_and_bias=mass_and_bias)


def gamma_at(t, gamma0, r1, alpha, gamma_max):
    """:func:`adaptive.gamma_at` at the times ``t`` (array)."""
    t = np.asarray(t, dtype=float)
    g = gamma0 + (1.0 - np.exp(-alpha * t)) * r1 if alpha != 0.0 else np.full_like(t, gamma0)
    return np.minimum(g, gamma_max)
