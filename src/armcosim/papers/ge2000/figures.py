"""Figures 7-12 of Ge, Huang & Lee (2000) for a run of the RBF neural-network controller.

A run whose controller reports the network and true norms (``M_hat_norm``, ``M_norm``, ...,
i.e. CoopRBFController) gets: object and tip tracking (fig. 7), contact force (fig. 8),
actuator commands (fig. 9), ``||M_hat^1||`` vs ``||M^1||`` (fig. 10), likewise C (fig. 11)
and G (fig. 12), plus the estimation-error norms ``||X_hat - X||`` and the joint errors
with the robust term (not in the paper).  The norms are Frobenius norms.

Registration in :data:`armcosim.plotting.FIGURE_SETS`::

    from ...plotting_ge import register as _register_ge_rbf; _register_ge_rbf(FIGURE_SETS)

This module imports nothing from :mod:`armcosim.plotting` (no import cycle).
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

__all__ = ["is_ge_rbf", "ge_rbf_figures", "register", "NAME"]

#: Name of the figure set in ``FIGURE_SETS``.
NAME = "ge2000-rbf"

_NORMS = ("M_hat_norm", "C_hat_norm", "G_hat_norm", "M_norm", "C_norm", "G_norm")


def _find(columns, suffix: str) -> str | None:
    hits = [c for c in columns if c.endswith("." + suffix)]
    return hits[0] if hits else None


def is_ge_rbf(columns) -> bool:
    """True for a Ge 2000 run with the RBF controller's norm outputs (and the plant's lambda)."""
    return all(_find(columns, s) for s in _NORMS + ("lambda", "f2", "tau[1]"))


from ...outputs import save_png  # noqa: E402


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, out_dir: Path, name: str) -> Path:
    from ...safeio import safe_filename
    path = Path(out_dir) / safe_filename(name.removesuffix(".png"), suffix=".png")
    fig.tight_layout()
    save_png(fig, path)
    _plt().close(fig)
    return path


def _plot(ax, t, data, cols, labels, styles=None) -> None:
    for i, (c, lab) in enumerate(zip(cols, labels)):
        if c is not None:
            ax.plot(t, data[c], (styles or ["-"] * len(cols))[i], label=lab, lw=1.2)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def ge_rbf_figures(data: np.ndarray, columns: list[str], out_dir: Path, title: str) -> list[Path]:
    """Write figures 7-12 (and two diagnostics) of a run; returns the PNG paths.

    Parameters
    ----------
    data : structured array
        ``time`` and ``instance.variable`` columns (``results.csv`` of ``armcosim run``).
    columns : list of str
        ``data.dtype.names``.
    out_dir : Path
        Existing folder for the PNGs.
    title : str
        Prefix of every figure title (the run folder's name).
    """
    plt = _plt()
    t = data["time"]
    f = lambda s: _find(columns, s)  # noqa: E731
    made = []

    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    _plot(axes[0], t, data, [f("x_d"), f("x")], ["x_d (object, desired)", "x (object)"], ["-", "--"])
    axes[0].set(ylabel="m", title=f"{title}: object and tip tracking, NN control (fig. 7)")
    _plot(axes[1], t, data, [f("xco_d"), f("tip_xo")], ["x_co desired (tip on object)", "x_co"],
          ["-", "--"])
    axes[1].set(xlabel="time (s)", ylabel="m")
    made.append(_save(fig, out_dir, "ge_rbf_fig07_tracking.png"))

    fig, ax = plt.subplots(figsize=(7, 4))
    _plot(ax, t, data, [f("lambda_d"), f("lambda")], ["lambda_d", "lambda"], ["-", "--"])
    ax.set(xlabel="time (s)", ylabel="contact force (N)", title=f"{title}: contact force, NN control (fig. 8)")
    made.append(_save(fig, out_dir, "ge_rbf_fig08_force.png"))

    fig, ax = plt.subplots(figsize=(7, 4))
    _plot(ax, t, data, [f("tau[1]"), f("tau[2]"), f("f2")], ["tau1 (N.m)", "tau2 (N.m)", "f2 (N)"],
          ["-", "--", "-."])
    ax.set(xlabel="time (s)", ylabel="command", title=f"{title}: actuator commands, NN control (fig. 9)")
    made.append(_save(fig, out_dir, "ge_rbf_fig09_commands.png"))

    for X, unit, no in (("M", "kg.m2", 10), ("C", "kg.m2/s", 11), ("G", "N.m", 12)):
        fig, ax = plt.subplots(figsize=(7, 4))
        _plot(ax, t, data, [f(f"{X}_norm"), f(f"{X}_hat_norm")],
              [f"||{X}^1|| (true, from p_true)", f"||{X}_hat^1|| (networks)"], ["-", "--"])
        ax.set(xlabel="time (s)", ylabel=f"Frobenius norm ({unit})",
               title=f"{title}: approximation of {X}^1 (fig. {no})")
        made.append(_save(fig, out_dir, f"ge_rbf_fig{no}_{X}_norm.png"))

    errs = [f(f"{X}_err_norm") for X in "MCG"]
    if all(errs):
        fig, ax = plt.subplots(figsize=(7, 4))
        for X, c in zip("MCG", errs):
            rel = data[c] / np.maximum(data[f(f"{X}_norm")], 1e-12)
            ax.semilogy(t, np.maximum(rel, 1e-6), label=f"||{X}_hat - {X}|| / ||{X}||", lw=1)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        ax.set(xlabel="time (s)", ylabel="relative error",
               title=f"{title}: network estimation errors (element-wise)")
        made.append(_save(fig, out_dir, "ge_rbf_estimation_errors.png"))

    if f("e[1]") is not None:
        fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        _plot(axes[0], t, data, [f("e[1]"), f("e[2]")], ["e1", "e2"])
        axes[0].set(ylabel="joint error (rad)", title=f"{title}: joint errors and robust term")
        _plot(axes[1], t, data, [f("robust[1]"), f("robust[2]")], ["K_s sat(r1/Delta)", "K_s sat(r2/Delta)"])
        axes[1].set(xlabel="time (s)", ylabel="N.m")
        made.append(_save(fig, out_dir, "ge_rbf_errors_robust.png"))
    return made


def register(figure_sets: list[tuple[str, Callable, Callable]]) -> None:
    """Append this figure set to ``figure_sets`` (``armcosim.plotting.FIGURE_SETS``) once."""
    if not any(name == NAME for name, _, _ in figure_sets):
        figure_sets.append((NAME, is_ge_rbf, ge_rbf_figures))
