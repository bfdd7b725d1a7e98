"""Closed-loop linear analysis of the computed-torque loop of Fotouhi 1999 with python-control.

* :func:`error_dynamics` -- the tracking-error system (15)-(16) as ``control.ss``: eigenvalues,
  natural frequency, damping and 2 % settling time per joint.
* :func:`plant_nlsys`, :func:`controller_nlsys`, :func:`closed_loop` -- the TLRM (eqs. 1-2,
  :func:`armcosim.models.tlrm.forward_dynamics`) and the computed-torque law (5)-(6)
  (:func:`armcosim.models.adaptive.computed_torque`) as ``control.nlsys`` blocks wired by
  ``control.interconnect``; the desired φ_d, φ̇_d, φ̈_d are external inputs and the
  estimates θ̂ are frozen (no adaptation).
* :func:`linearize_along` -- ``control.linearize`` of that loop about points of a desired
  trajectory (the arm on the trajectory, e = 0), rewritten in the error state
  x = [e1, ė1, e2, ė2], and compared with the ideal decoupled A of eq. (15).

With exact estimates the computed torque cancels the dynamics, ë = −Kv ė − Kp e holds
exactly, and the linearisation must equal A up to the forward-difference error of
``control.linearize``. With the case-1 initial estimates (m̂_a = 3, m̂_b = 1.5 instead of 4, 2)
the loop becomes ë = −M⁻¹M̂ (Kv ė + Kp e) + ..., coupled and with moved eigenvalues, and the
point e = 0 is no longer an equilibrium: the drift ``forcing`` = ẋ(e = 0) equals
B M̂⁻¹ W(φ̈) Φ of eq. (15) (eq. 10 at e = 0), which is checked against the regressor.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import control
import numpy as np

from ....models import adaptive, gains as model_gains, kinematics, tlrm
from .gains import as_pair, error_statespace, resolve_psi

__all__ = ["EllipseParameters", "ErrorDynamicsReport", "LinearizationPoint", "closed_loop",
           "controller_nlsys", "error_dynamics", "linear_error_response", "linearize_along",
           "plant_nlsys", "sampled_error_response", "settling_time"]

_PHI = ["phi[1]", "phi[2]"]
_DPHI = ["dphi[1]", "dphi[2]"]
_DES = ["phi_d[1]", "phi_d[2]", "dphi_d[1]", "dphi_d[2]", "ddphi_d[1]", "ddphi_d[2]"]
#: error state x = [e1, ė1, e2, ė2] from the plant state q = [φ1, φ2, φ̇1, φ̇2]: x = −P δq
_PERM = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)


class EllipseParameters(NamedTuple):
    """Desired ellipse of eq. (36), section 4.1 values (m, rad, rad/s)."""

    y0: float = 0.5
    z0: float = 0.5
    a: float = 0.5
    b: float = 0.23
    theta: float = math.pi / 4
    omega: float = 0.5
    l1: float = 1.0
    l2: float = 1.0
    elbow: int = 1

    def at(self, t: float) -> tuple:
        """(φ_d, φ̇_d, φ̈_d) at time t (s) as three arrays of two."""
        q = kinematics.ellipse_joint_trajectory(t, *self)
        return np.array(q[0:2]), np.array(q[2:4]), np.array(q[4:6])


# ---------------------------------------------------------------------------- error dynamics
@dataclass(frozen=True)
class ErrorDynamicsReport:
    """Eigen-structure of the error system (15): ẋ = A x + B v, e_f = C x.

    Attributes
    ----------
    eigenvalues : ndarray
        Of A (1/s), sorted.
    natural_frequency, damping : ndarray
        Per eigenvalue, from ``control.damp`` (rad/s, 1).
    settling_time : tuple of float
        Per joint, 2 % settling time (s) of e_j(t) from e_j(0) = 1, ė_j(0) = 0, which is
        1 − the step response of kp/(s² + kv s + kp); see :func:`settling_time`.
    system : control.StateSpace or None
        The error system (15)-(16) these numbers are of (``gains.error_statespace``), to go on with in
        python-control (``control.step_response(report.system)``, ...).
    """

    kp: tuple[float, float]
    kv: tuple[float, float]
    psi: tuple[float, float]
    eigenvalues: np.ndarray
    natural_frequency: np.ndarray
    damping: np.ndarray
    settling_time: tuple[float, float]
    system: control.StateSpace | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        return {"eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
                "natural_frequency": self.natural_frequency.tolist(),
                "damping": self.damping.tolist(), "settling_time_2pct": list(self.settling_time)}

    def format(self) -> str:
        lines = ["Error dynamics (15): x = [e1, de1, e2, de2]"]
        for z, w, d in zip(self.eigenvalues, self.natural_frequency, self.damping):
            lines.append(f"  eigenvalue {z.real:.6g}{z.imag:+.6g}j: w_n = {w:.6g} rad/s, zeta = {d:.6g}")
        lines.append("  2% settling time of e_j from a unit initial error: "
                     + ", ".join(f"joint {j + 1} {t:.4g} s" for j, t in enumerate(self.settling_time)))
        return "\n".join(lines)


def error_dynamics(kp: float | Sequence[float], kv: float | Sequence[float], *,
                   psi: float | Sequence[float] | None = None) -> ErrorDynamicsReport:
    """Eigenvalues, damping and settling times of the error dynamics (15) (kp 1/s², kv 1/s)."""
    kp2, kv2 = as_pair(kp, name="kp"), as_pair(kv, name="kv")
    psi2, _ = resolve_psi(kp2, kv2, psi)
    sys = error_statespace(kp2, kv2, psi2)
    wn, zeta, poles = control.damp(sys, doprint=False)
    order = np.lexsort((poles.imag, poles.real))
    ts = [settling_time(kp2[j], kv2[j]) for j in range(2)]
    return ErrorDynamicsReport(kp2, kv2, psi2, poles[order], np.asarray(wn)[order],
                               np.asarray(zeta)[order], (ts[0], ts[1]), system=sys)


def settling_time(kp: float, kv: float, *, threshold: float = 0.02) -> float:
    """Last time (s) at which |e(t)| = ``threshold`` for ë + kv ė + kp e = 0, e(0) = 1, ė(0) = 0.

    Found exactly (bracketed on a fine grid of the matrix exponential, then ``brentq``);
    ``control.step_info`` of kp/(s² + kv s + kp) gives the same value to its time-grid
    resolution. ``inf`` when the joint is not asymptotically stable.
    """
    from scipy.linalg import expm
    from scipy.optimize import brentq

    if not (kp > 0.0 and kv > 0.0):
        return math.inf
    A = np.array([[0.0, 1.0], [-kp, -kv]])
    rate = min(-np.linalg.eigvals(A).real)
    T = (math.log(1.0 / threshold) + 10.0) / rate * 2.0
    t = np.linspace(0.0, T, 20001)
    step = expm(A * (t[1] - t[0]))
    x = np.array([1.0, 0.0])
    vals = np.empty(t.size)
    for k in range(t.size):
        vals[k] = abs(x[0]) - threshold
        x = step @ x
    above = np.nonzero(vals > 0.0)[0]
    k = int(above[-1])
    if k == t.size - 1:
        return math.inf
    f = lambda s: abs((expm(A * s) @ np.array([1.0, 0.0]))[0]) - threshold   # noqa: E731
    return float(brentq(f, t[k], t[k + 1], xtol=1e-14))


def linear_error_response(kp: float | Sequence[float], kv: float | Sequence[float],
                          t: np.ndarray, x0: Sequence[float], *,
                          psi: float | Sequence[float] | None = None) -> np.ndarray:
    """Free response x(t) of eq. (15) (v = 0) by ``control.input_output_response``.

    ``x0 = [e1, ė1, e2, ė2]`` (rad, rad/s); returns an array (len(t), 4).
    """
    kp2, kv2 = as_pair(kp, name="kp"), as_pair(kv, name="kv")
    psi2, _ = resolve_psi(kp2, kv2, psi)
    sys = error_statespace(kp2, kv2, psi2)
    T = np.asarray(t, dtype=float)
    resp = control.input_output_response(sys, T, np.zeros((2, T.size)), X0=np.asarray(x0, dtype=float),
                                         return_x=True, solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-14})
    return np.asarray(resp.states).T


def sampled_error_response(kp: float | Sequence[float], kv: float | Sequence[float], step: float,
                           n_steps: int, x0: Sequence[float]) -> np.ndarray:
    """Error response x(t_k) of eq. (15) when the feedback is sampled and held (zero-order hold).

    What a co-simulation with communication step ``step`` (s) does to the ideal loop: per joint
    the double integrator ë = a is discretised exactly with ``control.c2d(..., "zoh")`` and
    closed with a_k = −kp e_k − kv ė_k. Its distance from :func:`linear_error_response` is the
    O(h) effect of the hold alone. Returns an array (n_steps + 1, 4), x = [e1, ė1, e2, ė2].
    """
    kp2, kv2 = as_pair(kp, name="kp"), as_pair(kv, name="kv")
    dbl = control.c2d(control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), np.zeros((2, 1))),
                      step, method="zoh")
    Ad = np.zeros((4, 4))
    for j in range(2):
        Ad[2 * j:2 * j + 2, 2 * j:2 * j + 2] = np.asarray(dbl.A) - np.asarray(dbl.B) @ np.array([[kp2[j], kv2[j]]])
    x = np.asarray(x0, dtype=float)
    out = np.empty((n_steps + 1, 4))
    out[0] = x
    for k in range(n_steps):
        x = Ad @ x
        out[k + 1] = x
    return out


# ---------------------------------------------------------------------------- nonlinear blocks
def plant_nlsys(arm: tlrm.ArmParameters, *, name: str = "plant") -> control.NonlinearIOSystem:
    """TLRM of eqs. (1)-(2) as ``control.nlsys``: state [φ1, φ2, φ̇1, φ̇2], input τ (N m)."""
    p = tlrm.base_parameters(arm)
    fr = tlrm.friction_of(arm)

    def update(t, x, u, params):
        dd = tlrm.forward_dynamics(x[0], x[1], x[2], x[3], u[0], u[1], p, arm.g, fr)
        return np.array([x[2], x[3], dd[0], dd[1]])

    def output(t, x, u, params):
        return np.asarray(x, dtype=float)

    return control.nlsys(update, output, states=_PHI + _DPHI, inputs=["tau[1]", "tau[2]"],
                         outputs=_PHI + _DPHI, name=name)


def controller_nlsys(kp: Sequence[float], kv: Sequence[float], theta_hat: Sequence[float], *,
                     geometry: Sequence[float] = (1.0, 1.0, 0.5, 0.5), g: float = 9.81,
                     name: str = "controller") -> control.NonlinearIOSystem:
    """Computed-torque law (5)-(6) as a static ``control.nlsys`` with frozen estimates.

    ``theta_hat`` are the controller's values of :data:`armcosim.models.tlrm.LINEAR_PARAMETERS`
    (10 entries; fewer are padded with zeros); ``geometry = (l1, l2, lc1, lc2)`` in m.
    """
    th = tuple(float(v) for v in theta_hat) + (0.0,) * (len(tlrm.LINEAR_PARAMETERS) - len(theta_hat))
    kp2, kv2 = tuple(kp), tuple(kv)
    geom = tuple(geometry)

    def output(t, x, u, params):
        phi, dphi, phid, dphid, ddphid = u[0:2], u[2:4], u[4:6], u[6:8], u[8:10]
        e = phid - phi
        de = dphid - dphi
        tau = adaptive.computed_torque(phi[0], phi[1], dphi[0], dphi[1], e[0], e[1], de[0], de[1],
                                       ddphid[0], ddphid[1], kp2, kv2, th, geom, g)
        return np.array(tau[:2])

    return control.nlsys(None, output, inputs=_PHI + _DPHI + _DES, outputs=["tau[1]", "tau[2]"],
                         name=name)


def closed_loop(arm: tlrm.ArmParameters, theta_hat: Sequence[float], *,
                kp: Sequence[float] = (225.0, 225.0), kv: Sequence[float] = (30.0, 30.0),
                geometry: Sequence[float] | None = None) -> control.InterconnectedSystem:
    """Plant and controller interconnected by signal name; inputs φ_d, φ̇_d, φ̈_d, outputs φ, φ̇, τ."""
    geom = (arm.l1, arm.l2, arm.lc1, arm.lc2) if geometry is None else tuple(geometry)
    plant = plant_nlsys(arm)
    ctrl = controller_nlsys(kp, kv, theta_hat, geometry=geom, g=arm.g)
    return control.interconnect([plant, ctrl], inplist=_DES, outlist=_PHI + _DPHI + ["tau[1]", "tau[2]"],
                                inputs=_DES, outputs=_PHI + _DPHI + ["tau[1]", "tau[2]"],
                                name="computed_torque_loop")


# ---------------------------------------------------------------------------- linearisation
@dataclass(frozen=True)
class LinearizationPoint:
    """``control.linearize`` of the loop at one point of the desired trajectory, in error state.

    Attributes
    ----------
    t : float
        Trajectory time (s).
    a : ndarray
        4x4 Jacobian ∂ẋ/∂x of the loop at e = 0, x = [e1, ė1, e2, ė2].
    a_ideal : ndarray
        A of eq. (15).
    max_abs_difference : float
        max |a − a_ideal| (1/s² or 1/s).
    coupling : float
        max |entries of a coupling joint 1 and joint 2|.
    eigenvalues, eigenvalues_ideal : ndarray
    forcing : ndarray
        ẋ at e = 0 (rad/s, rad/s²): [0, ë1, 0, ë2].
    forcing_expected : ndarray
        B M̂⁻¹ W(φ̈) Φ from eq. (15), with the regressor of eq. (42).
    linearized : control.StateSpace or None
        What ``control.linearize`` returned, in the loop's own coordinates (states φ, φ̇; inputs the
        desired φ_d, φ̇_d, φ̈_d; outputs φ, φ̇, τ): ``a`` is its A in error coordinates.
    """

    t: float
    a: np.ndarray
    a_ideal: np.ndarray
    max_abs_difference: float
    coupling: float
    eigenvalues: np.ndarray
    eigenvalues_ideal: np.ndarray
    forcing: np.ndarray
    forcing_expected: np.ndarray
    linearized: control.StateSpace | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        c = lambda z: [[float(v.real), float(v.imag)] for v in z]   # noqa: E731
        return {"t": self.t, "A": self.a.tolist(), "A_ideal": self.a_ideal.tolist(),
                "max_abs_difference": self.max_abs_difference, "coupling": self.coupling,
                "eigenvalues": c(self.eigenvalues), "eigenvalues_ideal": c(self.eigenvalues_ideal),
                "forcing": self.forcing.tolist(), "forcing_expected": self.forcing_expected.tolist()}


def linearize_along(times: Sequence[float], *, arm: tlrm.ArmParameters | None = None,
                    theta_hat: Sequence[float] | None = None,
                    kp: float | Sequence[float] = 225.0, kv: float | Sequence[float] = 30.0,
                    trajectory: EllipseParameters | None = None,
                    eps: float = 1e-6) -> list[LinearizationPoint]:
    """Linearise the computed-torque loop about the desired trajectory at ``times`` (s).

    Parameters
    ----------
    times : sequence of float
        Points of the trajectory (s).
    arm : ArmParameters, optional
        True plant parameters (default eq. 37).
    theta_hat : sequence of float, optional
        Controller estimates of LINEAR_PARAMETERS (default: exact, ``arm.linear_values()``).
    kp, kv : float or pair
        Gains (1/s², 1/s).
    trajectory : EllipseParameters, optional
        Default: section 4.1.
    eps : float
        Perturbation of ``control.linearize`` (forward differences).
    """
    arm = tlrm.ArmParameters() if arm is None else arm
    th = arm.linear_values() if theta_hat is None else tuple(theta_hat)
    traj = EllipseParameters() if trajectory is None else trajectory
    kp2, kv2 = as_pair(kp, name="kp"), as_pair(kv, name="kv")
    psi2, _ = resolve_psi(kp2, kv2, None)
    a_ideal, _, _ = model_gains.error_system(kp2, kv2, psi2)
    eig_ideal = np.sort_complex(np.linalg.eigvals(a_ideal))
    loop = closed_loop(arm, th, kp=kp2, kv=kv2)
    hat = arm._replace(**{n: v for n, v in zip(tlrm.LINEAR_PARAMETERS, th)})
    phi_theta = np.array(arm.linear_values()) - np.array(th)          # Φ = P − P̂, eq. (4)
    out = []
    for t in times:
        phid, dphid, ddphid = traj.at(float(t))
        x0 = np.concatenate([phid, dphid])
        u0 = np.concatenate([phid, dphid, ddphid])
        lin = control.linearize(loop, x0, u0, eps=eps)
        Aq = np.asarray(lin.A)
        A = _PERM @ Aq @ _PERM.T                       # x = −P δq: the sign cancels
        f0 = np.asarray(loop._rhs(float(t), x0, u0))   # [φ̇, φ̈] at e = 0
        forcing = np.array([dphid[0] - f0[0], ddphid[0] - f0[2], dphid[1] - f0[1], ddphid[1] - f0[3]])
        Mh, _ = tlrm.inertia_and_bias(phid, dphid, hat)
        r1, r2 = tlrm.regressor_rows(phid[0], phid[1], dphid[0], dphid[1], f0[2], f0[3],
                                     arm.l1, arm.l2, arm.lc1, arm.lc2, arm.g)
        W = np.array([r1, r2])
        v = np.linalg.solve(Mh, W @ phi_theta)
        expected = np.array([0.0, v[0], 0.0, v[1]])
        coupling = float(max(np.max(np.abs(A[0:2, 2:4])), np.max(np.abs(A[2:4, 0:2]))))
        out.append(LinearizationPoint(float(t), A, a_ideal, float(np.max(np.abs(A - a_ideal))), coupling,
                                      np.sort_complex(np.linalg.eigvals(A)), eig_ideal, forcing, expected,
                                      linearized=lin))
    return out
