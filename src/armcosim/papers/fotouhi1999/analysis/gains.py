"""Gain design report of Fotouhi 1999, sections 3.2-3.3: eqs. (14)-(16), (19)-(30).

Given the joint gains ``kp`` (1/s²) and ``kv`` (1/s) and optionally ψ (1/s), the report
holds ψ (eq. 29 unless given), Ω (eq. 30, i.e. eq. 23 with eq. 25), R (eq. 26), the
residuals of the two design identities

* ΩB = Cᵀ                (19)
* AᵀΩ + ΩA = −R          (21)

evaluated on the state-space matrices (15)-(16) as held by a :func:`control.ss` object, and
Ω recomputed by :func:`control.lyap` from that R (the Lyapunov equation (21) has a unique
solution when A is Hurwitz), compared with eq. (30).

A gain set that violates eq. (27) (kv_j > ψ_j > 0) or has kp_j ≤ 0 still gets a report; its
``problems`` say which joint, which equation and by how much.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import control
import numpy as np

from ....models import gains as model_gains

__all__ = ["DesignReport", "as_pair", "design_report", "error_statespace", "resolve_psi"]


def as_pair(value: float | Sequence[float], *, name: str) -> tuple[float, float]:
    """Per-joint value ``(v1, v2)`` from a scalar (both joints) or a sequence of two.

    Raises
    ------
    ValueError
        If ``value`` has not one or two entries or an entry is not a finite number.
    """
    if isinstance(value, (int, float, np.floating, np.integer)):
        vals = [float(value)]
    else:
        vals = [float(v) for v in value]
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2:
        raise ValueError(f"{name}: expected one value or one per joint (2), got {len(vals)}")
    for j, v in enumerate(vals, start=1):
        if not math.isfinite(v):
            raise ValueError(f"{name}[{j}]: expected a finite number, got {v!r}")
    return vals[0], vals[1]


def resolve_psi(kp: tuple[float, float], kv: tuple[float, float],
                psi: float | Sequence[float] | None) -> tuple[tuple[float, float], str]:
    """ψ per joint and where it came from: eq. (29) ψ_j = kv_j/(1 + kp_j) or ``"given"``.

    A given ψ_j of 0 means eq. (29) for that joint, as in the controller FMU's ``psi[j]``.
    """
    given = (0.0, 0.0) if psi is None else as_pair(psi, name="psi")
    out = []
    for j, (g, k, v) in enumerate(zip(given, kp, kv), start=1):
        if g == 0.0 and 1.0 + k == 0.0:
            raise ValueError(f"psi[{j}]: eq. (29) psi = kv/(1 + kp) is undefined for kp[{j}] = -1; "
                             "give psi explicitly")
        out.append(g if g != 0.0 else model_gains.default_psi(k, v))
    return (out[0], out[1]), ("eq29" if psi is None else "given")


def error_statespace(kp: tuple[float, float], kv: tuple[float, float],
                     psi: tuple[float, float]) -> control.StateSpace:
    """Tracking-error system (15)-(16) as ``control.ss``: ẋ = A x + B v, e_f = C x.

    State ``x = [e1, ė1, e2, ė2]`` (rad, rad/s), input ``v = M̂⁻¹ W Φ`` (rad/s²), output the
    filtered error ``e_f = ė + Ψ e`` of eq. (14) (rad/s).
    """
    A, B, C = model_gains.error_system(kp, kv, psi)
    return control.ss(A, B, C, np.zeros((2, 2)), states=["e[1]", "de[1]", "e[2]", "de[2]"],
                      inputs=["v[1]", "v[2]"], outputs=["e_f[1]", "e_f[2]"], name="error_dynamics")


@dataclass(frozen=True)
class DesignReport:
    """Gain design of eqs. (19)-(30) for one gain set.

    Attributes
    ----------
    kp, kv, psi : tuple of float
        Gains per joint (1/s², 1/s, 1/s).
    psi_source : str
        ``"eq29"`` or ``"given"``.
    A, B, C : ndarray
        Matrices (15)-(16), read back from the ``control.ss`` object.
    omega : ndarray
        Ω of eq. (30) (eq. 23 with eq. 25).
    r : ndarray
        R of eq. (26).
    r_diagonal : bool
        R has no off-diagonal entries (what eq. 25 was chosen for).
    r_eigenvalues, omega_eigenvalues : ndarray
        Ascending eigenvalues; both must be > 0.
    residual_19 : float
        max |ΩB − Cᵀ| (eq. 19).
    residual_21 : float
        max |AᵀΩ + ΩA + R| / max|R| (eq. 21), relative.
    omega_lyap : ndarray or None
        Solution of AᵀX + XA = −R by :func:`control.lyap`; ``None`` when A is not Hurwitz.
    lyap_relative_error : float or None
        max |omega_lyap − Ω| / max |Ω|.
    problems : list of str
        Why the gain set is not a valid design (empty when valid).
    system : control.StateSpace or None
        The error system (15)-(16) itself (:func:`error_statespace`: states ``e[1], de[1], e[2],
        de[2]``, input ``v``, output ``e_f``), to go on with in python-control
        (``control.bode(report.system)``, ``control.feedback``, ...); ``A``, ``B``, ``C`` are its matrices.
    """

    kp: tuple[float, float]
    kv: tuple[float, float]
    psi: tuple[float, float]
    psi_source: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    omega: np.ndarray
    r: np.ndarray
    r_diagonal: bool
    r_eigenvalues: np.ndarray
    omega_eigenvalues: np.ndarray
    residual_19: float
    residual_21: float
    omega_lyap: np.ndarray | None
    lyap_relative_error: float | None
    problems: list[str] = field(default_factory=list)
    system: control.StateSpace | None = field(default=None, repr=False, compare=False)

    @property
    def valid(self) -> bool:
        """True when R > 0 and Ω > 0 (eqs. 21, 27), i.e. ``problems`` is empty."""
        return not self.problems

    def to_dict(self) -> dict:
        """JSON-ready dictionary (arrays as nested lists)."""
        return {
            "kp": list(self.kp), "kv": list(self.kv), "psi": list(self.psi),
            "psi_source": self.psi_source,
            "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
            "Omega": self.omega.tolist(), "R": self.r.tolist(),
            "R_diagonal": self.r_diagonal, "R_eigenvalues": self.r_eigenvalues.tolist(),
            "Omega_eigenvalues": self.omega_eigenvalues.tolist(),
            "residual_eq19": self.residual_19, "residual_eq21": self.residual_21,
            "Omega_lyap": None if self.omega_lyap is None else self.omega_lyap.tolist(),
            "lyap_relative_error": self.lyap_relative_error,
            "valid": self.valid, "problems": list(self.problems),
        }

    def format(self) -> str:
        """Human-readable text."""
        f = _fmt_matrix
        lines = [
            "Gain design, Fotouhi 1999 eqs. (19)-(30)",
            f"  kp = {_fmt_pair(self.kp)} 1/s^2, kv = {_fmt_pair(self.kv)} 1/s",
            f"  psi = {_fmt_pair(self.psi)} 1/s ({'eq. (29) kv/(1+kp)' if self.psi_source == 'eq29' else 'given'})",
            "  Omega, eq. (30):", f(self.omega, "    "),
            "  R, eq. (26):", f(self.r, "    "),
            f"  R diagonal: {'yes' if self.r_diagonal else 'no'}; eigenvalues R: "
            + ", ".join(f"{v:.6g}" for v in self.r_eigenvalues)
            + "; Omega: " + ", ".join(f"{v:.6g}" for v in self.omega_eigenvalues),
            f"  check eq. (19) Omega B = C^T: max residual {self.residual_19:.3g}",
            f"  check eq. (21) A^T Omega + Omega A = -R: relative residual {self.residual_21:.3g}",
        ]
        if self.omega_lyap is None:
            lines.append("  control.lyap: skipped (A is not Hurwitz, eq. (21) has no unique solution)")
        else:
            lines.append(f"  control.lyap(A^T, R) vs eq. (30): relative difference {self.lyap_relative_error:.3g}")
        if self.problems:
            lines.append("  INVALID design:")
            lines += [f"    - {p}" for p in self.problems]
        else:
            lines.append("  valid design: R > 0 and Omega > 0")
        return "\n".join(lines)


def design_report(kp: float | Sequence[float], kv: float | Sequence[float], *,
                  psi: float | Sequence[float] | None = None) -> DesignReport:
    """Design report for the gains ``kp`` (1/s²), ``kv`` (1/s) and ψ (1/s, eq. 29 if None).

    Ω is eq. (30) (for any ψ: eq. 23 with the choice (25)); R is eq. (26); identities (19) and
    (21) are checked on the matrices of ``control.ss(A, B, C, 0)``; Ω is recomputed with
    ``control.lyap(Aᵀ, R)`` (which solves Aᵀ X + X A + R = 0) when A is Hurwitz.

    Returns
    -------
    DesignReport
        Never raises for a bad gain set; the reasons are in ``problems``.
    """
    kp2 = as_pair(kp, name="kp")
    kv2 = as_pair(kv, name="kv")
    psi2, source = resolve_psi(kp2, kv2, psi)
    sys = error_statespace(kp2, kv2, psi2)
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    omega = model_gains.omega_matrix(kp2, kv2, psi2)
    r = model_gains.r_matrix(kp2, kv2, psi2)
    res19 = float(np.max(np.abs(omega @ B - C.T)))
    lhs21 = A.T @ omega + omega @ A
    scale = max(float(np.max(np.abs(r))), 1e-300)
    res21 = float(np.max(np.abs(lhs21 + r)) / scale)
    r_diag = bool(np.all(lhs21 - np.diag(np.diag(lhs21)) == 0.0))
    problems = []
    for j in range(2):
        k, v, p = kp2[j], kv2[j], psi2[j]
        if not k > 0.0:
            problems.append(f"joint {j + 1}: kp = {k:.6g} 1/s^2 must be > 0 (A not Hurwitz; "
                            f"r{2 * j + 1}{2 * j + 1} = 2 kp psi = {2 * k * p:.6g}, eq. (26))")
        if not p > 0.0:
            problems.append(f"joint {j + 1}: psi = {p:.6g} 1/s must be > 0, eq. (27) "
                            f"(r{2 * j + 1}{2 * j + 1} = 2 kp psi = {2 * k * p:.6g} <= 0, eq. (26))")
        if not v > p:
            problems.append(f"joint {j + 1}: eq. (27) needs kv > psi, got kv = {v:.6g} 1/s <= psi = "
                            f"{p:.6g} 1/s (r{2 * j + 2}{2 * j + 2} = 2 (kv - psi) = {2 * (v - p):.6g} <= 0, eq. (26))")
    r_eig = np.linalg.eigvalsh(r)
    o_eig = np.linalg.eigvalsh(omega)
    for j in range(2):
        o11 = kp2[j] + psi2[j] * kv2[j]
        if not o11 > psi2[j] ** 2:
            problems.append(f"joint {j + 1}: Omega of eq. (30) is not positive definite: needs "
                            f"kp + psi kv = {o11:.6g} > psi^2 = {psi2[j] ** 2:.6g} (section 3.3)")
    omega_lyap = None
    lyap_err = None
    if np.all(np.real(np.linalg.eigvals(A)) < 0.0):
        omega_lyap = np.asarray(control.lyap(A.T, r))
        lyap_err = float(np.max(np.abs(omega_lyap - omega)) / np.max(np.abs(omega)))
    return DesignReport(kp2, kv2, psi2, source, A, B, C, omega, r, r_diag, r_eig, o_eig, res19,
                        res21, omega_lyap, lyap_err, problems, system=sys)


def _fmt_pair(p: Sequence[float]) -> str:
    return f"{p[0]:.6g}" if p[0] == p[1] else f"({p[0]:.6g}, {p[1]:.6g})"


def _fmt_matrix(m: np.ndarray, indent: str) -> str:
    return "\n".join(indent + "  ".join(f"{v:12.6g}" for v in row) for row in m)
