"""Figures 3-10 and 13 of Fotouhi et al. (1999) for a run of the adaptive computed-torque loop.

For a run with a controller reporting ``p_hat[k]`` and ``tau[i]``, a plant with ``phi[i]``
and ``tip_y``, a trajectory with ``phi_d[i]``: estimates against the true payload (fig. 3,
or the figure number the scenario's ``[metadata].estimates_figure`` gives), torques (4),
angle and rate errors (5, 6), desired vs actual angles and rates (7, 8), the tip path in the
yz plane (9), e_x and e_Φ on a log scale (10) and Γ(t) when it varies (13).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...figures import FigureSet, find_column, plot_lines, pyplot, save_figure
from ...safeio import read_regular

__all__ = ["FIGURES", "fotouhi_figures", "is_fotouhi"]


def is_fotouhi(columns) -> bool:
    """True for a run of the Fotouhi loop (estimates, torques, angles, desired angles, tip)."""
    return all(find_column(columns, s) for s in ("p_hat[1]", "tau[1]", "phi[1]", "phi_d[1]", "tip_y"))


def _scenario_metadata(run_dir: Path) -> dict:
    """The scenario's ``[metadata]`` table as recorded in run.json ({} if unreadable)."""
    try:
        meta = json.loads(read_regular(run_dir / "run.json", "run.json")).get("metadata", {})
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def _fotouhi(data, columns, out: Path, title: str, true_values: dict, *,
             estimates_figure: int = 3) -> list[Path]:
    plt = pyplot()
    t = data["time"]
    made = []
    f = lambda s: find_column(columns, s)

    fig, ax = plt.subplots(figsize=(7, 4))
    est = [c for c in columns if ".p_hat[" in c]
    # slots that change over the run are the estimated ones
    moving = [c for c in est if np.ptp(data[c]) > 0] or est[:2]
    names = {"p_hat[1]": "m_a", "p_hat[2]": "m_b", "p_hat[3]": "m1", "p_hat[4]": "m2",
             "p_hat[5]": "I1", "p_hat[6]": "I2"}
    for c in moving:
        short = c.split(".", 1)[1]
        line, = ax.plot(t, data[c], label=f"estimated {names.get(short, short)}")
        if short in true_values:
            ax.plot(t, true_values[short](t), "--", color=line.get_color(), lw=0.9,
                    label=f"true {names.get(short, short)}")
    ax.set(xlabel="time (s)", ylabel="mass (kg)", title=f"{title}: parameter estimates (fig. {estimates_figure})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    made.append(save_figure(fig, out, "fig03_estimates.png"))

    for name, cols, ylabel, labels, fig_no in (
            ("fig04_torques.png", ["tau[1]", "tau[2]"], "torque (N.m)", ["tau1", "tau2"], 4),
            ("fig05_angle_errors.png", ["e[1]", "e[2]"], "error (rad)", ["e1", "e2"], 5),
            ("fig06_rate_errors.png", ["de[1]", "de[2]"], "error (rad/s)", ["de1", "de2"], 6)):
        fig, ax = plt.subplots(figsize=(7, 4))
        plot_lines(ax, t, data, [f(c) for c in cols], labels)
        ax.set(xlabel="time (s)", ylabel=ylabel, title=f"{title} (fig. {fig_no})")
        made.append(save_figure(fig, out, name))

    for name, act, des, ylabel, fig_no in (("fig07_angles.png", "phi", "phi_d", "angle (rad)", 7),
                                           ("fig08_rates.png", "dphi", "dphi_d", "rate (rad/s)", 8)):
        fig, ax = plt.subplots(figsize=(7, 4))
        plot_lines(ax, t, data, [f(f"{des}[1]"), f(f"{act}[1]"), f(f"{des}[2]"), f(f"{act}[2]")],
               [f"{des}1 desired", f"{act}1", f"{des}2 desired", f"{act}2"], ["-", "--", "-", "--"])
        ax.set(xlabel="time (s)", ylabel=ylabel, title=f"{title}: desired and actual (fig. {fig_no})")
        made.append(save_figure(fig, out, name))

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    yd, zd, y, z = f("y_d"), f("z_d"), f("tip_y"), f("tip_z")
    axes[0].plot(data[yd], data[zd], "-", lw=2, label="desired")
    axes[0].plot(data[y], data[z], "--", lw=1, label="actual")
    axes[0].set(xlabel="y (m)", ylabel="z (m)", title="tip path (fig. 9)", aspect="equal")
    axes[0].grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    dev = np.hypot(data[y] - data[yd], data[z] - data[zd]) * 1e3
    axes[1].semilogy(t, np.maximum(dev, 1e-6))          # floor 1 nm: t = 0 starts exactly on the path
    axes[1].set(xlabel="time (s)", ylabel="|tip - desired| (mm)", title="tip deviation")
    axes[1].grid(True, which="both", alpha=0.3)
    made.append(save_figure(fig, out, "fig09_tip_path.png"))

    fig, ax = plt.subplots(figsize=(7, 4))
    for s, lab in (("e_x", "e_x = x' Omega x"), ("e_Phi", "e_Phi = Phi' Gamma^-1 Phi")):
        c = f(s)
        if c is not None:
            y = data[c]
            floor = 1e-9 * max(float(np.max(y)), 1e-300)   # e_x(0) = 0 when starting on the path
            ax.semilogy(t, np.maximum(y, floor), label=lab)
    ax.set(xlabel="time (s)", ylabel="norm", title=f"{title}: error norms (fig. 10)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    made.append(save_figure(fig, out, "fig10_error_norms.png"))

    gam = [c for c in columns if ".gamma[" in c and np.ptp(data[c]) > 0]
    if gam:
        fig, ax = plt.subplots(figsize=(7, 4))
        plot_lines(ax, t, data, gam, [c.split(".", 1)[1] for c in gam])
        ax.set(xlabel="time (s)", ylabel="gain", title=f"{title}: Gamma(t) (fig. 13)")
        made.append(save_figure(fig, out, "fig13_gamma.png"))
    return made


def _true_value_curves(run_dir: Path, columns) -> dict:
    """Piecewise-constant true m_a, m_b from the scenario's plant parameters and events."""
    meta_path = run_dir / "run.json"
    if not meta_path.is_file():
        return {}
    try:
        meta = json.loads(read_regular(meta_path, "run.json"))
        scenario = Path(meta.get("scenario", {}).get("path") if isinstance(meta.get("scenario"), dict)
                        else meta.get("scenario_path") or meta.get("scenario", ""))
        import tomllib
        doc = tomllib.loads(read_regular(scenario, "scenario file").decode("utf-8"))   # no device, FIFO
    except (OSError, ValueError, TypeError, AttributeError):
        return {}
    plant = next((n for n, c in doc.get("components", {}).items() if "TwoLinkArm" in c.get("fmu", "")), None)
    if plant is None:
        return {}
    pars = doc["components"][plant].get("parameters", {})
    curves = {}
    for slot, name, default in (("p_hat[1]", "m_a", 4.0), ("p_hat[2]", "m_b", 2.0)):
        changes = [(0.0, float(pars.get(name, default)))]
        for ev in doc.get("events", []):
            v = ev.get("set", {}).get(f"{plant}.{name}")
            if v is not None:
                changes.append((float(ev["time"]), float(v)))
        changes.sort()

        def curve(t, changes=changes):
            out = np.full_like(t, changes[0][1], dtype=float)
            for t0, v in changes[1:]:
                out[t >= t0 - 1e-12] = v
            return out
        curves[slot] = curve
    return curves


def fotouhi_figures(data, columns, out_dir: Path, title: str, run_dir: Path) -> list[Path]:
    """Write the paper's figures of a run; returns the PNG paths."""
    return _fotouhi(data, columns, out_dir, title, _true_value_curves(run_dir, columns),
                    estimates_figure=_scenario_metadata(run_dir).get("estimates_figure", 3))


FIGURES = (FigureSet("fotouhi1999", is_fotouhi, fotouhi_figures),)
