"""Figures 4-12 of Ge, Huang & Lee (2000): the model-based controller (4-6) and the RBF one (7-12).

A run of the model-based controller (the plant's ``lambda``, ``x_d``, ``tip_xo``, ``f2``)
gets object and tip tracking (fig. 4), contact force (fig. 5), actuator commands (fig. 6)
and the joint errors with the Lyapunov function V of eq. (43).
A run whose controller reports the network and true norms (``M_hat_norm``, ``M_norm``, ...,
i.e. CoopRBFController) gets: object and tip tracking (fig. 7), contact force (fig. 8),
actuator commands (fig. 9), ``||M_hat^1||`` vs ``||M^1||`` (fig. 10), likewise C (fig. 11)
and G (fig. 12), plus the estimation-error norms ``||X_hat - X||`` and the joint errors
with the robust term (not in the paper).  The norms are Frobenius norms.

The figure sets are :data:`FIGURES` (offered to :mod:`armcosim.plotting` by the paper).
"""
from __future__ import annotations

from pathlib import Path

from ..._lazy import np  # numpy on first use (the CLI start-up imports this module)

from ...figures import FigureSet, axis_label, figure_title, find_column, plot_lines, pyplot, save_figure

__all__ = ["FIGURES", "NAME", "ge_figures", "ge_rbf_figures", "is_ge", "is_ge_rbf"]

#: Name of the figure set in ``FIGURE_SETS``.
NAME = "ge2000-rbf"

_TIME = "time [s]"

_NORMS = ("M_hat_norm", "C_hat_norm", "G_hat_norm", "M_norm", "C_norm", "G_norm")


def is_ge(columns) -> bool:
    """True for a run of the Ge 2000 model-based loop (contact force, object path, tip on the object,
    prismatic force) and not of the RBF one: figs. 4-6 are the model-based controller's in the paper,
    an RBF run gets figs. 7-12 (:func:`is_ge_rbf`) only."""
    return (all(find_column(columns, s) for s in ("lambda", "lambda_d", "x_d", "tip_xo", "f2"))
            and not is_ge_rbf(columns))


def _tracking_force_commands(plt, t, data, f, out: Path, title: str, *, what: str, files, numbers,
                             force_styles, command_styles) -> list[Path]:
    """The three figures both controllers' sets open with: object and tip tracking, contact
    force, actuator commands (Ge 2000 figs. 4-6 for the model-based law, 7-9 for the NN law)."""
    made = []
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    plot_lines(axes[0], t, data, [f("x_d"), f("x")], ["x_d (object, desired)", "x (object)"], ["-", "--"])
    axes[0].set(ylabel=axis_label("position", "m"),
                title=figure_title(f"object and tip tracking{what} (Ge 2000 fig. {numbers[0]})", title))
    plot_lines(axes[1], t, data, [f("xco_d"), f("tip_xo")], ["x_co desired (tip on object)", "x_co"], ["-", "--"])
    axes[1].set(xlabel=_TIME, ylabel=axis_label("position", "m"))
    made.append(save_figure(fig, out, f"{files[0]}.png"))
    fig, ax = plt.subplots(figsize=(7, 4))
    plot_lines(ax, t, data, [f("lambda_d"), f("lambda")], ["lambda_d", "lambda"], force_styles)
    ax.set(xlabel=_TIME, ylabel=axis_label("contact force", "N"),
           title=figure_title(f"contact force{what} (Ge 2000 fig. {numbers[1]})", title))
    made.append(save_figure(fig, out, f"{files[1]}.png"))
    fig, ax = plt.subplots(figsize=(7, 4))
    plot_lines(ax, t, data, [f("tau[1]"), f("tau[2]"), f("f2")], ["tau1 [N.m]", "tau2 [N.m]", "f2 [N]"],
               command_styles)
    ax.set(xlabel=_TIME, ylabel="tau [N.m], f2 [N]",
           title=figure_title(f"actuator commands{what} (Ge 2000 fig. {numbers[2]})", title))
    made.append(save_figure(fig, out, f"{files[2]}.png"))
    return made


def ge_figures(data, columns, out: Path, title: str, run_dir: Path | None = None) -> list[Path]:
    """Ge, Huang & Lee 2000 figures 4-6 (object and tip tracking, force, commands)."""
    plt = pyplot()
    t = data["time"]
    f = lambda s: find_column(columns, s)
    made = _tracking_force_commands(
        plt, t, data, f, out, title, what="", files=("ge_fig4_tracking", "ge_fig5_force", "ge_fig6_commands"),
        numbers=(4, 5, 6), force_styles=["-", "-"], command_styles=None)
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    plot_lines(axes[0], t, data, [f("e[1]"), f("e[2]")], ["e1", "e2"])
    axes[0].set(ylabel=axis_label("joint error", "rad"),
                title=figure_title("joint errors and Lyapunov function", title))
    if f("V") is not None:
        axes[1].semilogy(t, np.maximum(data[f("V")], 1e-12))
        axes[1].grid(True, which="both", alpha=0.3)
    axes[1].set(xlabel=_TIME, ylabel=axis_label("V, eq. (43)", "J"))
    made.append(save_figure(fig, out, "ge_errors_lyapunov.png"))
    return made


def is_ge_rbf(columns) -> bool:
    """True for a Ge 2000 run with the RBF controller's norm outputs (and the plant's lambda)."""
    return all(find_column(columns, s) for s in _NORMS + ("lambda", "f2", "tau[1]"))


def ge_rbf_figures(data: np.ndarray, columns: list[str], out_dir: Path, title: str,
                   run_dir: Path | None = None) -> list[Path]:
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
    plt = pyplot()
    t = data["time"]
    f = lambda s: find_column(columns, s)  # noqa: E731
    made = _tracking_force_commands(
        plt, t, data, f, out_dir, title, what=", NN control",
        files=("ge_rbf_fig07_tracking", "ge_rbf_fig08_force", "ge_rbf_fig09_commands"), numbers=(7, 8, 9),
        force_styles=["-", "--"], command_styles=["-", "--", "-."])

    for X, unit, no in (("M", "kg.m2", 10), ("C", "kg.m2/s", 11), ("G", "N.m", 12)):
        fig, ax = plt.subplots(figsize=(7, 4))
        plot_lines(ax, t, data, [f(f"{X}_norm"), f(f"{X}_hat_norm")],
              [f"||{X}^1|| (true, from p_true)", f"||{X}_hat^1|| (networks)"], ["-", "--"])
        ax.set(xlabel=_TIME, ylabel=axis_label("Frobenius norm", unit),
               title=figure_title(f"approximation of {X}^1 (Ge 2000 fig. {no})", title))
        made.append(save_figure(fig, out_dir, f"ge_rbf_fig{no}_{X}_norm.png"))

    errs = [f(f"{X}_err_norm") for X in "MCG"]
    if all(errs):
        fig, ax = plt.subplots(figsize=(7, 4))
        for X, c in zip("MCG", errs):
            rel = data[c] / np.maximum(data[f(f"{X}_norm")], 1e-12)
            ax.semilogy(t, np.maximum(rel, 1e-6), label=f"||{X}_hat - {X}|| / ||{X}||", lw=1)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        ax.set(xlabel=_TIME, ylabel=axis_label("relative error", "1"),
               title=figure_title("network estimation errors (element-wise)", title))
        made.append(save_figure(fig, out_dir, "ge_rbf_estimation_errors.png"))

    if f("e[1]") is not None:
        fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        plot_lines(axes[0], t, data, [f("e[1]"), f("e[2]")], ["e1", "e2"])
        axes[0].set(ylabel=axis_label("joint error", "rad"), title=figure_title("joint errors and robust term", title))
        plot_lines(axes[1], t, data, [f("robust[1]"), f("robust[2]")], ["K_s sat(r1/Delta)", "K_s sat(r2/Delta)"])
        axes[1].set(xlabel=_TIME, ylabel=axis_label("robust term", "N.m"))
        made.append(save_figure(fig, out_dir, "ge_rbf_errors_robust.png"))
    return made


FIGURES = (FigureSet("ge2000", is_ge, ge_figures), FigureSet(NAME, is_ge_rbf, ge_rbf_figures))
