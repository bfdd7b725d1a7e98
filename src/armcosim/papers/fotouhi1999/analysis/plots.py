"""PNG plots for the gain analysis: Bode and Nyquist of G(s), and the SPR map over (kp, kv).

G(s) = (s + ψ)/(s² + kv s + kp) is the filtered-error transfer function of Fotouhi 1999,
section 3.3. The SPR map colours each grid point by the SPR margin ε* of
:func:`armcosim.papers.fotouhi1999.analysis.spr.spr_margin` (the largest ε with G(s − ε) positive real, 1/s)
and marks the points that are not SPR.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .gains import as_pair, resolve_psi
from .spr import joint_spr, spr_margin

__all__ = ["SPRMap", "bode_png", "nyquist_png", "spr_map", "spr_map_png"]


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _transfer_functions(kp, kv, psi) -> list:
    import control
    kp2, kv2 = as_pair(kp, name="kp"), as_pair(kv, name="kv")
    psi2, _ = resolve_psi(kp2, kv2, psi)
    joints = [0] if (kp2[0], kv2[0], psi2[0]) == (kp2[1], kv2[1], psi2[1]) else [0, 1]
    out = []
    for j in joints:
        label = "joints 1, 2" if len(joints) == 1 else f"joint {j + 1}"
        G = control.tf([1.0, psi2[j]], [1.0, kv2[j], kp2[j]], name=f"G ({label})")
        out.append((G, label, kp2[j], kv2[j], psi2[j]))
    return out


def bode_png(path: str | Path, kp: float | Sequence[float], kv: float | Sequence[float], *,
             psi: float | Sequence[float] | None = None) -> Path:
    """Bode plot of G(s) per joint (magnitude, phase in deg, ω in rad/s) saved as PNG."""
    import control
    plt = _pyplot()
    tfs = _transfer_functions(kp, kv, psi)
    wn = max(math.sqrt(abs(t[2])) for t in tfs) or 1.0
    omega = np.logspace(math.log10(min(min(t[4] for t in tfs if t[4] > 0) if any(t[4] > 0 for t in tfs) else wn, wn) / 100),
                        math.log10(wn * 100), 800)
    cplt = control.bode_plot([t[0] for t in tfs], omega, dB=True, deg=True, wrap_phase=True,
                             title="Bode plot of G(s) = (s + psi)/(s^2 + kv s + kp)")
    fig = cplt.figure
    fig.set_size_inches(7, 6)
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def nyquist_png(path: str | Path, kp: float | Sequence[float], kv: float | Sequence[float], *,
                psi: float | Sequence[float] | None = None) -> Path:
    """Nyquist plot of G(jω) per joint saved as PNG; SPR keeps it in Re > 0."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 5))
    for G, label, k, v, p in _transfer_functions(kp, kv, psi):
        w = np.concatenate([[0.0], np.logspace(-3, 4, 4000) * max(math.sqrt(abs(k)), 1e-3)])
        resp = G(1j * w)
        resp = np.asarray(resp).ravel()
        ax.plot(resp.real, resp.imag, label=f"{label}: psi = {p:.4g}")
        ax.plot(resp.real, -resp.imag, "--", color=ax.lines[-1].get_color(), alpha=0.5)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("Re G(jw) (s)")
    ax.set_ylabel("Im G(jw) (s)")
    ax.set_title("Nyquist plot of G(s); SPR: Re G(jw) > 0 for all w")
    ax.legend()
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


@dataclass(frozen=True)
class SPRMap:
    """SPR verdict and margin over a kp-kv grid.

    Attributes
    ----------
    kp, kv : ndarray
        Grid axes (1/s², 1/s).
    psi_rule : str
        ``"eq29"`` or ``"fixed:VALUE"``.
    psi : ndarray
        ψ at each point, shape (len(kv), len(kp)).
    spr : ndarray of bool
        Analytic SPR verdict, same shape.
    margin : ndarray
        ε* (1/s), same shape.
    """

    kp: np.ndarray
    kv: np.ndarray
    psi_rule: str
    psi: np.ndarray
    spr: np.ndarray
    margin: np.ndarray

    def to_dict(self) -> dict:
        return {"kp": self.kp.tolist(), "kv": self.kv.tolist(), "psi_rule": self.psi_rule,
                "psi": self.psi.tolist(), "spr": self.spr.tolist(), "margin": self.margin.tolist(),
                "n_points": int(self.spr.size), "n_spr": int(self.spr.sum())}

    def format(self) -> str:
        n, k = int(self.spr.size), int(self.spr.sum())
        lines = [f"SPR map, psi rule {self.psi_rule}: {k} of {n} grid points SPR"]
        if k < n:
            bad = np.argwhere(~self.spr)
            i, j = bad[0]
            lines.append(f"  first failing point: kp = {self.kp[j]:.6g}, kv = {self.kv[i]:.6g}, "
                         f"psi = {self.psi[i, j]:.6g}")
            rep = joint_spr(float(self.kp[j]), float(self.kv[i]), float(self.psi[i, j]),
                            ispassive=False, kyp=False)
            lines += [f"    - {r}" for r in rep.reasons]
        if k:
            lines.append(f"  SPR margin e* over the SPR points: {self.margin[self.spr].min():.4g} .. "
                         f"{self.margin[self.spr].max():.4g} 1/s")
        return "\n".join(lines)


def parse_psi_rule(rule: str) -> float | None:
    """``"eq29"`` → None; ``"fixed:VALUE"`` → VALUE (1/s). Raises ValueError otherwise."""
    if rule == "eq29":
        return None
    if rule.startswith("fixed:"):
        try:
            v = float(rule[6:])
        except ValueError:
            raise ValueError(f"psi-rule: expected 'fixed:<number>', got {rule!r}") from None
        if not math.isfinite(v):
            raise ValueError(f"psi-rule: expected a finite value, got {rule!r}")
        return v
    raise ValueError(f"psi-rule: expected 'eq29' or 'fixed:VALUE', got {rule!r}")


def spr_map(kp: Sequence[float], kv: Sequence[float], *, psi_rule: str = "eq29") -> SPRMap:
    """Analytic SPR verdict and margin ε* on the grid ``kp`` x ``kv`` (ψ by ``psi_rule``)."""
    fixed = parse_psi_rule(psi_rule)
    kp_a = np.asarray(kp, dtype=float)
    kv_a = np.asarray(kv, dtype=float)
    psi = np.empty((kv_a.size, kp_a.size))
    spr = np.zeros(psi.shape, dtype=bool)
    margin = np.zeros(psi.shape)
    for i, v in enumerate(kv_a):
        for j, k in enumerate(kp_a):
            p = fixed if fixed is not None else (v / (1.0 + k) if k != -1.0 else math.nan)
            psi[i, j] = p
            margin[i, j] = spr_margin(k, v, p) if math.isfinite(p) else 0.0
            spr[i, j] = margin[i, j] > 0.0
    return SPRMap(kp_a, kv_a, psi_rule, psi, spr, margin)


def spr_map_png(path: str | Path, smap: SPRMap) -> Path:
    """Plot an :class:`SPRMap`: colour = ε* (1/s, log scale), grey = not SPR."""
    plt = _pyplot()
    from matplotlib.colors import LogNorm
    fig, ax = plt.subplots(figsize=(7, 5))
    m = np.where(smap.spr, smap.margin, np.nan)
    extent = None
    finite = m[np.isfinite(m)]
    norm = LogNorm(vmin=finite.min(), vmax=finite.max()) if finite.size and finite.min() > 0 and finite.max() > finite.min() else None
    dkp = (smap.kp[1] - smap.kp[0]) / 2 if smap.kp.size > 1 else 0.5
    dkv = (smap.kv[1] - smap.kv[0]) / 2 if smap.kv.size > 1 else 0.5
    extent = (smap.kp[0] - dkp, smap.kp[-1] + dkp, smap.kv[0] - dkv, smap.kv[-1] + dkv)
    ax.imshow(np.where(smap.spr, np.nan, 1.0), origin="lower", extent=extent, aspect="auto",
              cmap="Greys", vmin=0.0, vmax=2.0, interpolation="nearest")
    im = ax.imshow(m, origin="lower", extent=extent, aspect="auto", cmap="viridis", norm=norm,
                   interpolation="nearest")
    fig.colorbar(im, ax=ax, label="SPR margin e* = min(psi, kv - psi, |Re pole|) (1/s)")
    ax.set_xlabel("kp (1/s^2)")
    ax.set_ylabel("kv (1/s)")
    n, k = int(smap.spr.size), int(smap.spr.sum())
    ax.set_title(f"SPR of (s + psi)/(s^2 + kv s + kp), psi {smap.psi_rule}: {k}/{n} (grey: not SPR)", fontsize=10)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
