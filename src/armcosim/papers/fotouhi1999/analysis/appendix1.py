"""Γ estimate of Fotouhi 1999, Appendix 1, eq. (41), at the initial state of a scenario.

Eq. (40) asks the two parts of the global error (17) to be comparable,
Φᵀ Γ⁻¹ Φ ≈ xᵀ Ω x. Integrating the update law (20) over the identification period t_x with
U = Wᵀ M̂⁻¹ frozen at its value U0 at t = 0 gives Φ0 ≈ Γ U0 Bᵀ Ωᵀ x_m t_x / 2 and, using
eq. (40), the matrix relation

    Ω B U0ᵀ Γ U0 Bᵀ Ω t_x² / 4 ≈ Ω                                   (41)

How (41) is reduced to diagonal γ_i (our choice; the paper does not say)
------------------------------------------------------------------------
By eq. (19), Bᵀ Ωᵀ = C, so the left side of (41) is Cᵀ S C with the 2x2 matrix
S = U0ᵀ Γ U0 t_x²/4. It has rank at most 2 while Ω (4x4) has rank 4, so (41) cannot hold as
written. Eq. (30) splits Ω exactly as

    Ω = Cᵀ C + diag(kp1 + ψ1 kv1 − ψ1², 0, kp2 + ψ2 kv2 − ψ2², 0),

i.e. xᵀΩx = |e_f|² + Σ_j (kp_j + ψ_j kv_j − ψ_j²) e_j². The second part lives on position
errors with e_f = 0, which the update law (20) never sees, and S = I₂ is the largest S (in
the matrix order) with Cᵀ S C ≼ Ω (take x with e = 0: ėᵀ S ė ≤ |ė|²). We therefore match the
e_f part of Ω and solve

    U0ᵀ Γ U0 = (4 / t_x²) I₂

for a diagonal Γ = diag(γ_1..γ_r) by non-negative least squares on the three independent
entries of this symmetric 2x2 relation (off-diagonal entry weighted by √2, i.e. the Frobenius
norm). ``residual`` says how well a diagonal Γ can do (it cannot do well when the columns of
W are nearly parallel at t = 0). For comparison ``gamma_full`` is the exact symmetric
solution (U0⁺)ᵀ S U0⁺ (unique when r = 2 and U0 is invertible), generally not diagonal.

``match="position"`` instead matches (40) along a pure position error x_m = (e, ė = 0),
where xᵀCᵀSCx = ψ_j² S_jj e_j² must equal (kp_j + ψ_j kv_j) e_j², i.e. the target
(4/t_x²) diag((kp_j + ψ_j kv_j)/ψ_j²). Because ψ_j is small (eq. 29) this is about
(kp + ψ kv)/ψ² ≈ 1.3·10⁴ times larger for kp = 225, kv = 30; the two choices bracket the
gains one can defend from (41), and the default is the one that never makes e_Φ(0) exceed
e_x.

U0 is evaluated at t = 0 from the model functions exactly as the controller FMU does it: the
estimated inertia M̂ of :func:`armcosim.models.adaptive.computed_torque` with the initial
estimates, and the regressor W of eq. (42) at the plant's measured acceleration, which is
the plant's response (:func:`armcosim.models.tlrm.forward_dynamics`, true parameters) to
the initial computed torque.

Units: U0 in 1/(kg s²) for mass parameters; γ_i in kg² s² (eq. 31: dp̂/dt = Γ U e_f).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import nnls

from ....models import gains as model_gains, tlrm
from .gains import as_pair, resolve_psi

__all__ = ["GammaEstimate", "InitialState", "estimate_gamma", "gamma_for_scenario", "initial_state"]


@dataclass(frozen=True)
class InitialState:
    """Signals of a Fotouhi scenario at t = start (SI units)."""

    names: tuple[str, ...]        #: estimated parameters (subset of tlrm.LINEAR_PARAMETERS)
    phi: np.ndarray               #: plant angles (rad)
    dphi: np.ndarray              #: plant rates (rad/s)
    ddphi: np.ndarray             #: measured acceleration (rad/s²)
    m_hat: np.ndarray             #: estimated inertia M̂ (kg m²)
    w: np.ndarray                 #: regressor W, 2 x r (columns: names)
    kp: tuple[float, float]
    kv: tuple[float, float]
    psi: tuple[float, float]
    gamma: tuple[float, ...]      #: the scenario's own γ_i(0), for comparison
    p_hat0: tuple[float, ...]     #: initial estimates of ``names``
    p_true: tuple[float, ...]     #: plant values of ``names``


def initial_state(scenario: str | Path, *, fmu_path: str | Path | None = None) -> InitialState:
    """Evaluate a Fotouhi scenario's loop at t = start with the model functions.

    Parameter defaults come from the FMUs' modelDescriptions (via
    :func:`armcosim.papers.fotouhi1999.reference.load_setup`), so the FMUs must be findable.
    """
    from ..reference import ClosedLoop, load_setup

    setup = load_setup(scenario, fmu_path=fmu_path)
    loop = ClosedLoop(setup)
    P = setup.plant
    y = [P["phi0[1]"], P["phi0[2]"], P["dphi0[1]"], P["dphi0[2]"]] + [loop.known[i] for i in loop.est]
    _, th, _, _, m, dd, _ = loop.signals(setup.start, y)
    r1, r2 = tlrm.regressor_rows(y[0], y[1], y[2], y[3], dd[0], dd[1], *loop.geom, loop.gc)
    names = tuple(tlrm.LINEAR_PARAMETERS[i] for i in loop.est)
    W = np.array([[r1[i] for i in loop.est], [r2[i] for i in loop.est]])
    gam = loop.gammas(setup.start)
    true = setup.plant
    return InitialState(names, np.array(y[:2]), np.array(y[2:4]), np.array(dd),
                        np.array([[m[0], m[1]], [m[1], m[2]]]), W, loop.kp, loop.kv, loop.psi,
                        tuple(gam[i] for i in loop.est), tuple(th[i] for i in loop.est),
                        tuple(float(true[n]) if n in true else float("nan") for n in names))


@dataclass(frozen=True)
class GammaEstimate:
    """Result of :func:`estimate_gamma`.

    Attributes
    ----------
    tx : float
        Identification period (s).
    match : str
        ``"ef"`` (default) or ``"position"``: which part of Ω eq. (41) is matched to.
    names : tuple of str
        Estimated parameters.
    u0 : ndarray
        U0 = Wᵀ M̂⁻¹ at t = 0, r x 2.
    target : ndarray
        Right side after the reduction: (4/t_x²) I₂ for ``match="ef"`` (1/s²).
    gamma : ndarray
        Diagonal γ_i (non-negative least squares).
    residual : float
        ‖U0ᵀ diag(γ) U0 − target‖_F / ‖target‖_F.
    gamma_full : ndarray
        Symmetric least-norm solution of U0ᵀ Γ U0 = target (not diagonal in general).
    scenario_gamma : tuple of float
        The scenario's γ_i(0), for comparison.
    kp, kv, psi : tuple of float
    omega_remainder : ndarray
        Ω − CᵀC = diag(kp + ψ kv − ψ², 0, ...): the part of Ω no Γ can match.
    """

    tx: float
    match: str
    names: tuple[str, ...]
    u0: np.ndarray
    target: np.ndarray
    gamma: np.ndarray
    residual: float
    gamma_full: np.ndarray
    scenario_gamma: tuple[float, ...]
    kp: tuple[float, float]
    kv: tuple[float, float]
    psi: tuple[float, float]
    omega_remainder: np.ndarray

    def to_dict(self) -> dict:
        return {"tx": self.tx, "names": list(self.names), "U0": self.u0.tolist(),
                "target": self.target.tolist(), "gamma": self.gamma.tolist(),
                "residual": self.residual, "gamma_full": self.gamma_full.tolist(),
                "scenario_gamma": list(self.scenario_gamma), "kp": list(self.kp),
                "kv": list(self.kv), "psi": list(self.psi),
                "omega_remainder_diagonal": np.diag(self.omega_remainder).tolist(),
                "match": self.match,
                "reduction": ("U0^T Gamma U0 = (4/tx^2) I (e_f part of Omega)" if self.match == "ef" else
                              "U0^T Gamma U0 = (4/tx^2) diag((kp + psi kv)/psi^2) (position-error direction)")
                + ", diagonal Gamma by NNLS"}

    def format(self) -> str:
        lines = [f"Appendix 1, eq. (41): Gamma for identification time t_x = {self.tx:.6g} s",
                 ("  reduction: U0^T Gamma U0 = (4/t_x^2) I, the e_f part of Omega = C^T C + diag(kp + psi kv - psi^2, 0)"
                  if self.match == "ef" else
                  "  reduction: U0^T Gamma U0 = (4/t_x^2) diag((kp + psi kv)/psi^2), (40) along a position error"),
                 "  U0 = W^T Mhat^-1 at t = 0 (rows: " + ", ".join(self.names) + "):"]
        lines += ["    " + "  ".join(f"{v:12.6g}" for v in row) for row in self.u0]
        lines.append("  gamma (diagonal, NNLS): " + ", ".join(
            f"{n} {g:.6g}" for n, g in zip(self.names, self.gamma)) + f"  (relative residual {self.residual:.3g})")
        lines.append("  exact symmetric Gamma (not diagonal):")
        lines += ["    " + "  ".join(f"{v:12.6g}" for v in row) for row in self.gamma_full]
        lines.append("  scenario's gamma(0): " + ", ".join(f"{g:.6g}" for g in self.scenario_gamma))
        return "\n".join(lines)


def estimate_gamma(u0: np.ndarray, tx: float, *, kp: float | Sequence[float] = 225.0,
                   kv: float | Sequence[float] = 30.0, psi: float | Sequence[float] | None = None,
                   names: Sequence[str] | None = None,
                   scenario_gamma: Sequence[float] | None = None,
                   match: str = "ef") -> GammaEstimate:
    """Diagonal Γ from eq. (41) for U0 = Wᵀ M̂⁻¹ (r x 2) and identification time ``tx`` (s).

    See the module docstring for the reduction of the matrix relation to diagonal γ_i.

    Raises
    ------
    ValueError
        If ``tx`` is not > 0 or ``u0`` is not r x 2.
    """
    if not (isinstance(tx, (int, float)) and math.isfinite(tx) and tx > 0.0):
        raise ValueError(f"tx: expected an identification time > 0 s, got {tx!r}")
    U = np.asarray(u0, dtype=float)
    if U.ndim != 2 or U.shape[1] != 2:
        raise ValueError(f"u0: expected an r x 2 matrix, got shape {U.shape}")
    kp2, kv2 = as_pair(kp, name="kp"), as_pair(kv, name="kv")
    psi2, _ = resolve_psi(kp2, kv2, psi)
    if match == "ef":
        target = (4.0 / tx ** 2) * np.eye(2)
    elif match == "position":
        target = (4.0 / tx ** 2) * np.diag([(kp2[j] + psi2[j] * kv2[j]) / psi2[j] ** 2 for j in range(2)])
    else:
        raise ValueError(f"match: expected 'ef' or 'position', got {match!r}")
    r = U.shape[0]
    s2 = math.sqrt(2.0)
    # U0ᵀ diag(γ) U0 = Σ_i γ_i u_iᵀ u_i with u_i the i-th row of U0
    M = np.array([[U[i, 0] ** 2 for i in range(r)],
                  [s2 * U[i, 0] * U[i, 1] for i in range(r)],
                  [U[i, 1] ** 2 for i in range(r)]])
    rhs = np.array([target[0, 0], s2 * target[0, 1], target[1, 1]])
    gamma, _ = nnls(M, rhs)
    fit = U.T @ np.diag(gamma) @ U
    residual = float(np.linalg.norm(fit - target) / np.linalg.norm(target))
    Up = np.linalg.pinv(U)                       # 2 x r
    gamma_full = Up.T @ target @ Up
    omega = model_gains.omega_matrix(kp2, kv2, psi2)
    _, _, C = model_gains.error_system(kp2, kv2, psi2)
    return GammaEstimate(float(tx), match, tuple(names) if names is not None else tuple(f"p{i + 1}" for i in range(r)),
                         U, target, gamma, residual, 0.5 * (gamma_full + gamma_full.T),
                         tuple(scenario_gamma) if scenario_gamma is not None else (),
                         kp2, kv2, psi2, omega - C.T @ C)


def gamma_for_scenario(scenario: str | Path, tx: float, *, kp: float | Sequence[float] | None = None,
                       kv: float | Sequence[float] | None = None,
                       psi: float | Sequence[float] | None = None,
                       fmu_path: str | Path | None = None, match: str = "ef") -> GammaEstimate:
    """:func:`estimate_gamma` at the initial state of a scenario (gains default to the scenario's)."""
    st = initial_state(scenario, fmu_path=fmu_path)
    u0 = st.w.T @ np.linalg.inv(st.m_hat)
    return estimate_gamma(u0, tx, kp=st.kp if kp is None else kp, kv=st.kv if kv is None else kv,
                          psi=(st.psi if (kp is None and kv is None) else None) if psi is None else psi,
                          names=st.names, scenario_gamma=st.gamma, match=match)

