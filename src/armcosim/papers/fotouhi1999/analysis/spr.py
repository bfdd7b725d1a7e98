"""SPR report for the filtered-error transfer function of Fotouhi 1999, section 3.3.

Per joint j, eqs. (15)-(16) give e_f = G(s) (M̂⁻¹WΦ)_j with

    G(s) = (s + ψ) / (s² + kv s + kp)                               (section 3.3)

    Re G(jω) = ((kv − ψ) ω² + ψ kp) / ((kp − ω²)² + kv² ω²)          (paper's expression
                                                                      over |den|²)

G (strictly proper, relative degree 1) is strictly positive real iff

1. G is Hurwitz (kp > 0, kv > 0),
2. Re G(jω) > 0 for all ω ≥ 0, and
3. lim_{ω→∞} ω² Re G(jω) = kv − ψ > 0

(Slotine & Li 1991, the paper's ref. [14]; Khalil, Lemma 6.1).

Minimum of Re G(jω), exactly. With u = ω² ≥ 0, Re G = (a u + b)/(u² + c u + d) where
a = kv − ψ, b = ψ kp, c = kv² − 2 kp, d = kp². Its derivative vanishes where

    a u² + 2 b u − (a d − b c) = 0,

so the infimum over ω ∈ [0, ∞) is the least of Re G at u = 0, at the non-negative real
roots of that quadratic, and the limit 0 as u → ∞. When a > 0 and b > 0 the infimum is this
limit 0⁺, approached but not attained (``omega_at_min = inf``); condition 3 is what keeps
it from being reached too fast. When a < 0, Re G crosses zero at ω_c = sqrt(ψ kp/(ψ − kv))
and is most negative at a finite ω*.

Cross-checks
------------
* ``control.ispassive`` on G (positive real, non-strict) and on G(s − ε) = the same family
  with A + εI (SPR ⇔ G(s − ε) is PR for some ε > 0); ``ispassive`` returns ``sol["x"] is not
  None`` and ignores the SDP status, so the status of the cvxopt call it makes is recorded
  here (``trusted`` is True only for status ``"optimal"``). ε is fixed without looking at the
  verdict: 10⁻³ times the smallest non-zero |Re| of the poles and the zero; gain sets within
  about that relative distance of the SPR boundary are beyond what this check resolves.
* Kalman-Yakubovich-Popov (strictly proper form): G is SPR iff there is P = Pᵀ > 0 with
  AᵀP + PA < 0 and PB = Cᵀ. Solved as a cvxopt SDP maximising t subject to
  AᵀP + PA ≼ −tI, P ≽ tI, t ≤ 1, PB = Cᵀ; feasible iff the status is optimal, t* > 0 and the
  returned P passes an independent eigenvalue check. The analytic certificate is the joint's
  block of Ω (eq. 30), for which AᵀΩ + ΩA = −R (eq. 21): it certifies SPR iff R > 0.
"""
from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import control
import numpy as np

from ....models import gains as model_gains
from .gains import as_pair, error_statespace, resolve_psi

__all__ = ["JointSPR", "KYPCheck", "PassivityCheck", "SPRReport", "joint_spr", "kyp_sdp",
           "re_g", "spr_margin", "spr_report"]

#: Strict-feasibility threshold for the KYP margin t* (dimensionless, P normalised by PB = Cᵀ).
KYP_MARGIN_TOL = 1e-7


def re_g(omega: float | np.ndarray, kp: float, kv: float, psi: float) -> np.ndarray:
    """Re G(jω) of G(s) = (s + ψ)/(s² + kv s + kp), section 3.3 (ω in rad/s; result in s)."""
    w2 = np.asarray(omega, dtype=float) ** 2
    num = (kv - psi) * w2 + psi * kp
    den = (kp - w2) ** 2 + kv * kv * w2
    with np.errstate(divide="ignore", invalid="ignore"):
        return num / den


def _joint_matrices(kp: float, kv: float, psi: float) -> tuple:
    A = np.array([[0.0, 1.0], [-kp, -kv]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[psi, 1.0]])
    return A, B, C


@dataclass(frozen=True)
class KYPCheck:
    """KYP certificate search: P > 0, AᵀP + PA < 0, PB = Cᵀ.

    Attributes
    ----------
    method : str
        ``"sdp"`` (cvxopt) or ``"analytic"`` (Ω of eq. 30).
    feasible : bool
        A certificate was found and verified.
    status : str
        Solver status (``"optimal"``, ``"primal infeasible"``, ...) or ``"analytic"``.
    margin : float
        min(λ_min(P), λ_min(−(AᵀP + PA))) of the returned P (positive iff certified).
    residual : float
        max |PB − Cᵀ|.
    P : ndarray or None
    """

    method: str
    feasible: bool
    status: str
    margin: float
    residual: float
    P: np.ndarray | None

    def to_dict(self) -> dict:
        return {"method": self.method, "feasible": self.feasible, "status": self.status,
                "margin": _json_float(self.margin), "residual": _json_float(self.residual),
                "P": None if self.P is None else self.P.tolist()}


@dataclass(frozen=True)
class PassivityCheck:
    """``control.ispassive`` on G and on the shifted G(s − ε), with the SDP statuses."""

    passive: bool
    status: str
    shift: float
    shifted_passive: bool
    shifted_status: str

    @property
    def trusted(self) -> bool:
        """Both SDPs ended with status ``"optimal"`` or ``"primal infeasible"``."""
        ok = ("optimal", "primal infeasible")
        return self.status in ok and self.shifted_status in ok

    @property
    def spr(self) -> bool:
        """SPR verdict of this check: G(s − ε) passive, with a trusted status."""
        return self.shifted_passive and self.shifted_status == "optimal"

    def to_dict(self) -> dict:
        return {"passive": self.passive, "status": self.status, "shift": self.shift,
                "shifted_passive": self.shifted_passive, "shifted_status": self.shifted_status,
                "trusted": self.trusted, "spr": self.spr}


@dataclass(frozen=True)
class JointSPR:
    """SPR report of G(s) = (s + ψ)/(s² + kv s + kp) for one joint.

    Attributes
    ----------
    joint : int
        1 or 2.
    kp, kv, psi : float
        1/s², 1/s, 1/s.
    poles, zeros : ndarray
        Of G (rad/s), from ``control.tf``.
    hurwitz : bool
        All poles in the open left half-plane.
    re_at_zero : float
        Re G(0) = ψ/kp (s).
    min_re : float
        Infimum of Re G(jω) over ω ≥ 0 (s), found exactly (see module docstring).
    omega_at_min : float
        Where it occurs (rad/s); ``inf`` when it is the limit ω → ∞ (not attained).
    crossover : float or None
        ω (rad/s) at which Re G(jω) changes sign, if it does.
    hf_limit : float
        lim ω² Re G(jω) = kv − ψ (1/s).
    margin : float
        :func:`spr_margin`, the largest ε with G(s − ε) PR (1/s).
    spr : bool
        The analytic verdict.
    reasons : list of str
        Why it is not SPR (empty when SPR).
    failing_frequency : float or None
        First ω (rad/s) where an SPR condition fails (0 for Re G(0) ≤ 0, ω_c for a sign change,
        ``inf`` for the high-frequency condition); None when SPR or when only Hurwitz fails.
    grid_min : float
        Minimum of Re G on ω = 0 and a logarithmic grid 10⁻³..10⁴·ω_n (a sanity check of ``min_re``).
    passivity : PassivityCheck or None
    kyp_sdp : KYPCheck or None
    kyp_analytic : KYPCheck
    G : control.TransferFunction or None
        G(s) itself, as ``poles`` and ``zeros`` were computed from (``control.bode(j.G)``,
        ``control.nyquist_response(j.G)``, ...).
    """

    joint: int
    kp: float
    kv: float
    psi: float
    poles: np.ndarray
    zeros: np.ndarray
    hurwitz: bool
    re_at_zero: float
    min_re: float
    omega_at_min: float
    crossover: float | None
    hf_limit: float
    margin: float
    spr: bool
    reasons: list[str]
    failing_frequency: float | None
    grid_min: float
    passivity: PassivityCheck | None
    kyp_sdp: KYPCheck | None
    kyp_analytic: KYPCheck
    G: control.TransferFunction | None = field(default=None, repr=False, compare=False)

    @property
    def verdict(self) -> str:
        return "SPR" if self.spr else "not SPR"

    @property
    def checks_agree(self) -> bool:
        """Analytic verdict, ispassive (shifted) and both KYP checks give the same answer."""
        votes = [self.spr, self.kyp_analytic.feasible]
        if self.passivity is not None:
            votes.append(self.passivity.spr)
        if self.kyp_sdp is not None:
            votes.append(self.kyp_sdp.feasible)
        return all(v == votes[0] for v in votes)

    def to_dict(self) -> dict:
        return {
            "joint": self.joint, "kp": self.kp, "kv": self.kv, "psi": self.psi,
            "poles": _complex_list(self.poles), "zeros": _complex_list(self.zeros),
            "hurwitz": self.hurwitz, "re_at_zero": _json_float(self.re_at_zero),
            "min_re": _json_float(self.min_re), "omega_at_min": _json_float(self.omega_at_min),
            "crossover": _json_float(self.crossover), "hf_limit": self.hf_limit,
            "spr_margin": self.margin,
            "verdict": self.verdict, "spr": self.spr, "reasons": list(self.reasons),
            "failing_frequency": _json_float(self.failing_frequency),
            "grid_min": _json_float(self.grid_min),
            "ispassive": None if self.passivity is None else self.passivity.to_dict(),
            "kyp_sdp": None if self.kyp_sdp is None else self.kyp_sdp.to_dict(),
            "kyp_analytic": self.kyp_analytic.to_dict(),
            "checks_agree": self.checks_agree,
        }

    def format(self) -> str:
        lines = [f"  joint {self.joint}: G(s) = (s {'+' if self.psi >= 0 else '-'} {abs(self.psi):.6g})"
                 f"/(s^2 + {self.kv:.6g} s + {self.kp:.6g})",
                 "    poles: " + ", ".join(_fmt_c(p) for p in self.poles)
                 + "; zeros: " + ", ".join(_fmt_c(z) for z in self.zeros),
                 f"    Re G(0) = {self.re_at_zero:.6g} s; min Re G(jw) = {self.min_re:.6g} s at w = "
                 + (f"{self.omega_at_min:.6g} rad/s" if math.isfinite(self.omega_at_min)
                    else "inf (limit, not attained)"),
                 f"    w^2 Re G(jw) -> kv - psi = {self.hf_limit:.6g} 1/s; "
                 f"largest e with G(s - e) PR: {self.margin:.6g} 1/s"]
        if self.crossover is not None:
            lines.append(f"    Re G(jw) changes sign at w = {self.crossover:.6g} rad/s")
        lines.append(f"    verdict: {self.verdict}")
        lines += [f"      - {r}" for r in self.reasons]
        if self.passivity is not None:
            p = self.passivity
            lines.append(f"    control.ispassive: G {p.passive} ({p.status}); G(s - {p.shift:.3g}) "
                         f"{p.shifted_passive} ({p.shifted_status})")
        if self.kyp_sdp is not None:
            k = self.kyp_sdp
            lines.append(f"    KYP SDP: {'feasible' if k.feasible else 'infeasible'} ({k.status}, "
                         f"margin {k.margin:.3g})")
        k = self.kyp_analytic
        lines.append(f"    KYP with Omega of eq. (30): {'certifies SPR' if k.feasible else 'no certificate'}"
                     f" (margin {k.margin:.3g})")
        lines.append(f"    checks agree: {'yes' if self.checks_agree else 'NO'}")
        return "\n".join(lines)


@dataclass(frozen=True)
class SPRReport:
    """SPR reports of both joints (and the 4-state KYP check of the full system).

    ``system`` is the 2-input, 2-output error system (15)-(16) as a ``control.StateSpace``
    (v -> e_f, the G of both joints on its diagonal): ``control.ss2tf(report.system)`` gives back each
    joint's ``JointSPR.G``.
    """

    joints: list[JointSPR]
    kyp_full: KYPCheck | None = None
    problems: list[str] = field(default_factory=list)
    system: control.StateSpace | None = field(default=None, repr=False, compare=False)

    @property
    def spr(self) -> bool:
        return all(j.spr for j in self.joints)

    @property
    def verdict(self) -> str:
        return "SPR" if self.spr else "not SPR"

    @property
    def checks_agree(self) -> bool:
        ok = all(j.checks_agree for j in self.joints)
        if self.kyp_full is not None:
            ok = ok and (self.kyp_full.feasible == self.spr)
        return ok

    def to_dict(self) -> dict:
        return {"verdict": self.verdict, "spr": self.spr, "checks_agree": self.checks_agree,
                "joints": [j.to_dict() for j in self.joints],
                "kyp_full": None if self.kyp_full is None else self.kyp_full.to_dict(),
                "problems": list(self.problems)}

    def format(self) -> str:
        lines = [f"SPR of G(s) = (s + psi)/(s^2 + kv s + kp), section 3.3: {self.verdict}"]
        lines += [j.format() for j in self.joints]
        if self.kyp_full is not None:
            k = self.kyp_full
            lines.append(f"  KYP SDP on the 4-state system (15)-(16): "
                         f"{'feasible' if k.feasible else 'infeasible'} ({k.status}, margin {k.margin:.3g})")
        return "\n".join(lines)


def spr_margin(kp: float, kv: float, psi: float) -> float:
    """Largest ε ≥ 0 (1/s) with G(s − ε) positive real; G is SPR iff it is > 0.

    G(s − ε) = (s + ψ − ε)/(s² + (kv − 2ε) s + kp − kv ε + ε²) is the same family with
    ψ' = ψ − ε and kv' − ψ' = kv − ψ − ε, so ε* = min(ψ, kv − ψ, min |Re pole|) (poles in the
    open left half-plane), and 0 (clipped) when G is not SPR. This is the margin of the
    realization (15)-(16), the one the Lyapunov function of section 3.3 lives on: the largest
    ε for which a KYP certificate P > 0 of (A + εI, B, C) exists. At an exact pole-zero
    cancellation (kp − kv ψ + ψ² = 0) the transfer function alone, 1/(s + kv − ψ), would allow
    ε up to kv − ψ, and ``control.ispassive`` (which only asks P ≽ 0) takes that view. It bounds the exponential rate
    the SPR property guarantees.
    """
    if not (kp > 0.0 and kv > 0.0):
        return 0.0
    disc = kv * kv - 4.0 * kp
    slow = (kv - math.sqrt(disc)) / 2.0 if disc >= 0.0 else kv / 2.0
    return max(0.0, min(psi, kv - psi, slow))


def _minimum(kp: float, kv: float, psi: float) -> tuple[float, float]:
    """Exact infimum of Re G(jω) over ω ≥ 0 and its ω (inf for the limit ω → ∞)."""
    a, b, c, d = kv - psi, psi * kp, kv * kv - 2.0 * kp, kp * kp
    cands = [0.0]
    if a != 0.0:
        roots = np.roots([a, 2.0 * b, -(a * d - b * c)])
        cands += [float(r.real) for r in roots if abs(r.imag) <= 1e-12 * max(1.0, abs(r)) and r.real > 0.0]
    elif b != 0.0 and -c / 2.0 > 0.0:
        cands.append(-c / 2.0)
    best_u, best = math.inf, 0.0          # the limit ω → ∞: Re G → 0
    for u in cands:
        v = float(re_g(math.sqrt(u), kp, kv, psi))
        if math.isnan(v):
            continue
        if v < best or (v == best and not math.isfinite(best_u)):
            best_u, best = u, v
    # poles on the imaginary axis (kv = 0): Re G unbounded below near ω = sqrt(kp)
    if kv == 0.0 and kp > 0.0 and psi != 0.0:
        return -math.inf, math.sqrt(kp)
    return best, (math.sqrt(best_u) if math.isfinite(best_u) else math.inf)


@contextlib.contextmanager
def _recorded_sdp_status() -> Iterator[list]:
    """Record the status of every ``cvxopt.solvers.sdp`` call made inside the block."""
    import cvxopt.solvers as solvers
    original = solvers.sdp
    statuses: list = []

    def wrapped(*args, **kwargs):
        sol = original(*args, **kwargs)
        statuses.append(sol["status"])
        return sol

    solvers.sdp = wrapped
    try:
        yield statuses
    finally:
        solvers.sdp = original


def _ispassive(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[bool, str]:
    sys = control.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])))
    with _recorded_sdp_status() as statuses:
        try:
            passive = bool(control.ispassive(sys))
        except ValueError as exc:            # ill-conditioned LMI (ZeroDivisionError inside)
            return False, f"error: {exc}"
    return passive, statuses[-1] if statuses else "no solver call"


def kyp_sdp(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> KYPCheck:
    """Search P = Pᵀ with P ≽ tI, AᵀP + PA ≼ −tI, PB = Cᵀ maximising t ≤ 1 (cvxopt SDP).

    The returned P is verified independently (eigenvalues, residual); ``feasible`` needs the
    status ``"optimal"``, t* > :data:`KYP_MARGIN_TOL` and the verification to pass.
    """
    import cvxopt
    from scipy.linalg import qr

    n, m = B.shape
    basis = []
    for i in range(n):
        for j in range(i + 1):
            E = np.zeros((n, n))
            E[i, j] = E[j, i] = 1.0
            basis.append(E)
    nv = len(basis) + 1
    eye = np.eye(n)
    G1 = np.column_stack([(A.T @ E + E @ A).flatten(order="F") for E in basis] + [eye.flatten(order="F")])
    G2 = np.column_stack([(-E).flatten(order="F") for E in basis] + [eye.flatten(order="F")])
    Gl = np.zeros((1, nv))
    Gl[0, -1] = 1.0
    Aeq = np.array([[(E @ B)[i, k] for E in basis] + [0.0] for k in range(m) for i in range(n)])
    beq = np.array([C.T[i, k] for k in range(m) for i in range(n)])
    # drop duplicate equality rows (cvxopt needs full row rank)
    _, rr, piv = qr(Aeq.T, pivoting=True)
    rank = int(np.sum(np.abs(np.diag(rr)) > 1e-12 * max(1.0, abs(rr[0, 0]))))
    keep = np.sort(piv[:rank])
    c = np.zeros(nv)
    c[-1] = -1.0
    try:
        sol = cvxopt.solvers.sdp(cvxopt.matrix(c), Gl=cvxopt.matrix(Gl), hl=cvxopt.matrix([1.0]),
                                 Gs=[cvxopt.matrix(G1), cvxopt.matrix(G2)],
                                 hs=[cvxopt.matrix(np.zeros((n, n))), cvxopt.matrix(np.zeros((n, n)))],
                                 A=cvxopt.matrix(Aeq[keep]), b=cvxopt.matrix(beq[keep]),
                                 options={"show_progress": False})
    except (ValueError, ArithmeticError) as exc:
        return KYPCheck("sdp", False, f"error: {exc}", math.nan, math.nan, None)
    status = sol["status"]
    if sol["x"] is None:
        return KYPCheck("sdp", False, status, math.nan, math.nan, None)
    x = np.array(sol["x"]).ravel()
    P = sum(xi * E for xi, E in zip(x[:-1], basis))
    margin, residual = _certificate(A, B, C, P)
    feasible = status == "optimal" and x[-1] > KYP_MARGIN_TOL and margin > 0.0 and residual < 1e-6
    return KYPCheck("sdp", bool(feasible), status, margin, residual, P)


def _certificate(A: np.ndarray, B: np.ndarray, C: np.ndarray, P: np.ndarray) -> tuple[float, float]:
    lyap = A.T @ P + P @ A
    margin = min(float(np.linalg.eigvalsh(P)[0]), float(-np.linalg.eigvalsh(0.5 * (lyap + lyap.T))[-1]))
    residual = float(np.max(np.abs(P @ B - C.T)))
    return margin, residual


def _analytic_kyp(kp: float, kv: float, psi: float) -> KYPCheck:
    A, B, C = _joint_matrices(kp, kv, psi)
    P = np.array([[kp + psi * kv, psi], [psi, 1.0]])      # joint block of eq. (30)
    margin, residual = _certificate(A, B, C, P)
    return KYPCheck("analytic", bool(margin > 0.0 and residual == 0.0), "analytic", margin, residual, P)


def joint_spr(kp: float, kv: float, psi: float, *, joint: int = 1, ispassive: bool = True,
              kyp: bool = True) -> JointSPR:
    """SPR report of G(s) = (s + ψ)/(s² + kv s + kp) (kp in 1/s², kv and ψ in 1/s)."""
    G = control.tf([1.0, psi], [1.0, kv, kp])
    poles = np.sort_complex(np.asarray(control.poles(G), dtype=complex))
    zeros = np.asarray(control.zeros(G), dtype=complex)
    hurwitz = bool(np.all(poles.real < 0.0))
    re0 = float(re_g(0.0, kp, kv, psi)) if kp != 0.0 else (math.inf if psi > 0 else -math.inf)
    min_re, w_min = _minimum(kp, kv, psi)
    a = kv - psi
    crossover = None
    if a < 0.0 and psi * kp > 0.0:
        crossover = math.sqrt(psi * kp / (psi - kv))
    elif a > 0.0 and psi * kp < 0.0:
        crossover = math.sqrt(-psi * kp / a)
    reasons: list[str] = []
    failing = None
    if not hurwitz:
        bad = ", ".join(_fmt_c(p) for p in poles if p.real >= 0.0)
        reasons.append(f"not Hurwitz: pole(s) {bad} not in the open left half-plane (needs kp > 0 and kv > 0)")
    if not psi > 0.0:
        reasons.append(f"zero at s = {-psi:.6g} is not in the open left half-plane (psi = {psi:.6g} <= 0, eq. (27))")
    if not re0 > 0.0:
        reasons.append(f"Re G(j0) = psi/kp = {re0:.6g} s <= 0 at w = 0")
        failing = 0.0
    elif min_re < 0.0:
        where = (f"for w > {crossover:.6g} rad/s" if crossover is not None
                 else f"near w = {w_min:.6g} rad/s")
        reasons.append(f"Re G(jw) < 0 {where}; minimum {min_re:.6g} s at w = {w_min:.6g} rad/s"
                       + (f" (psi = {psi:.6g} > kv = {kv:.6g}, eq. (27))" if psi > kv else ""))
        failing = crossover if crossover is not None else w_min
    if not a > 0.0:
        reasons.append(f"high-frequency limit w^2 Re G(jw) -> kv - psi = {a:.6g} 1/s <= 0 as w -> inf"
                       + (" (positive real at best, not strictly)" if min_re >= 0.0 and re0 > 0.0 else ""))
        if failing is None:
            failing = math.inf
    spr = not reasons
    wn = math.sqrt(abs(kp)) if kp != 0.0 else 1.0
    grid = np.concatenate([[0.0], np.logspace(-3, 4, 20001) * wn])
    grid_vals = re_g(grid, kp, kv, psi)
    grid_min = float(np.nanmin(grid_vals)) if np.any(np.isfinite(grid_vals)) else math.nan
    A, B, C = _joint_matrices(kp, kv, psi)
    passivity = None
    if ispassive:
        scales = [abs(p.real) for p in poles if p.real != 0.0] + [abs(z.real) for z in zeros if z.real != 0.0]
        eps = 1e-3 * min(scales) if scales else 1e-6
        ok, st = _ispassive(A, B, C)
        ok_s, st_s = _ispassive(A + eps * np.eye(2), B, C)
        passivity = PassivityCheck(ok, st, eps, ok_s, st_s)
    return JointSPR(joint, kp, kv, psi, poles, zeros, hurwitz, re0, min_re, w_min, crossover, a,
                    spr_margin(kp, kv, psi), spr,
                    reasons, failing, grid_min, passivity, kyp_sdp(A, B, C) if kyp else None,
                    _analytic_kyp(kp, kv, psi), G=G)


def spr_report(kp: float | Sequence[float], kv: float | Sequence[float], *,
               psi: float | Sequence[float] | None = None, ispassive: bool = True,
               kyp: bool = True) -> SPRReport:
    """SPR report for both joints (ψ from eq. 29 when None), plus KYP on the 4-state system."""
    kp2 = as_pair(kp, name="kp")
    kv2 = as_pair(kv, name="kv")
    psi2, _ = resolve_psi(kp2, kv2, psi)
    joints = [joint_spr(kp2[j], kv2[j], psi2[j], joint=j + 1, ispassive=ispassive, kyp=kyp)
              for j in range(2)]
    A, B, C = model_gains.error_system(kp2, kv2, psi2)
    full = kyp_sdp(A, B, C) if kyp else None
    problems = [f"joint {j.joint}: {r}" for j in joints for r in j.reasons]
    return SPRReport(joints, full, problems, system=error_statespace(kp2, kv2, psi2))


def _json_float(v: float | None):
    if v is None:
        return None
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return float(v)


def _complex_list(z: np.ndarray) -> list:
    return [[float(c.real), float(c.imag)] for c in z]


def _fmt_c(z: complex) -> str:
    z = complex(z)
    if z.imag == 0.0:
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"
