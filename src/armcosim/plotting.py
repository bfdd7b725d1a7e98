"""``armcosim plot RUN_DIR``: PNG figures from a run's ``results.csv``.

Figure sets are chosen from the columns present. For the Fotouhi system (a controller with
``p_hat[k]``, a plant with ``phi[i]`` and ``tip_y``, a trajectory with ``phi_d[i]``) they
correspond to the paper's figures 3-10 (estimates, torques, angle and rate errors, desired vs
actual angles and rates, tip path in the yz plane, e_x and e_Φ on a log scale). Any other
run gets one figure per component with its outputs. Further figure sets register in
:data:`FIGURE_SETS`.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from .outputs import save_png
from .safeio import read_regular, safe_filename

#: (name, detector(columns) -> bool, maker(data, columns, out_dir, title) -> list[Path])
FIGURE_SETS: list[tuple[str, Callable, Callable]] = []


def _find(columns, suffix: str) -> str | None:
    hits = [c for c in columns if c.endswith("." + suffix)]
    return hits[0] if hits else None


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, out_dir: Path, name: str) -> Path:
    # the name may come from a column name (``_generic``): one plain file name, in out_dir
    path = Path(out_dir) / safe_filename(name.removesuffix(".png"), suffix=".png")
    fig.tight_layout()
    save_png(fig, path)
    _plt().close(fig)
    return path


def _lines(ax, t, data, cols, labels, styles=None):
    for i, (c, lab) in enumerate(zip(cols, labels)):
        if c is not None:
            ax.plot(t, data[c], (styles or ["-"] * len(cols))[i], label=lab, lw=1.2)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def _is_fotouhi(columns) -> bool:
    return all(_find(columns, s) for s in ("p_hat[1]", "tau[1]", "phi[1]", "phi_d[1]", "tip_y"))


def _scenario_metadata(run_dir: Path) -> dict:
    """The scenario's ``[metadata]`` table as recorded in run.json ({} if unreadable)."""
    try:
        meta = json.loads(read_regular(run_dir / "run.json", "run.json")).get("metadata", {})
    except (OSError, ValueError):
        return {}
    return meta if isinstance(meta, dict) else {}


def _fotouhi(data, columns, out: Path, title: str, true_values: dict, *,
             estimates_figure: int = 3) -> list[Path]:
    plt = _plt()
    t = data["time"]
    made = []
    f = lambda s: _find(columns, s)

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
    made.append(_save(fig, out, "fig03_estimates.png"))

    for name, cols, ylabel, labels, fig_no in (
            ("fig04_torques.png", ["tau[1]", "tau[2]"], "torque (N.m)", ["tau1", "tau2"], 4),
            ("fig05_angle_errors.png", ["e[1]", "e[2]"], "error (rad)", ["e1", "e2"], 5),
            ("fig06_rate_errors.png", ["de[1]", "de[2]"], "error (rad/s)", ["de1", "de2"], 6)):
        fig, ax = plt.subplots(figsize=(7, 4))
        _lines(ax, t, data, [f(c) for c in cols], labels)
        ax.set(xlabel="time (s)", ylabel=ylabel, title=f"{title} (fig. {fig_no})")
        made.append(_save(fig, out, name))

    for name, act, des, ylabel, fig_no in (("fig07_angles.png", "phi", "phi_d", "angle (rad)", 7),
                                           ("fig08_rates.png", "dphi", "dphi_d", "rate (rad/s)", 8)):
        fig, ax = plt.subplots(figsize=(7, 4))
        _lines(ax, t, data, [f(f"{des}[1]"), f(f"{act}[1]"), f(f"{des}[2]"), f(f"{act}[2]")],
               [f"{des}1 desired", f"{act}1", f"{des}2 desired", f"{act}2"], ["-", "--", "-", "--"])
        ax.set(xlabel="time (s)", ylabel=ylabel, title=f"{title}: desired and actual (fig. {fig_no})")
        made.append(_save(fig, out, name))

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
    made.append(_save(fig, out, "fig09_tip_path.png"))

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
    made.append(_save(fig, out, "fig10_error_norms.png"))

    gam = [c for c in columns if ".gamma[" in c and np.ptp(data[c]) > 0]
    if gam:
        fig, ax = plt.subplots(figsize=(7, 4))
        _lines(ax, t, data, gam, [c.split(".", 1)[1] for c in gam])
        ax.set(xlabel="time (s)", ylabel="gain", title=f"{title}: Gamma(t) (fig. 13)")
        made.append(_save(fig, out, "fig13_gamma.png"))
    return made


def _is_ge(columns) -> bool:
    return all(_find(columns, s) for s in ("lambda", "lambda_d", "x_d", "tip_xo", "f2"))


def _ge(data, columns, out: Path, title: str) -> list[Path]:
    """Ge, Huang & Lee 2000 figures 4-6 (object and tip tracking, force, commands)."""
    plt = _plt()
    t = data["time"]
    f = lambda s: _find(columns, s)
    made = []
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    _lines(axes[0], t, data, [f("x_d"), f("x")], ["x_d (object, desired)", "x (object)"], ["-", "--"])
    axes[0].set(ylabel="m", title=f"{title}: object and tip tracking (fig. 4)")
    _lines(axes[1], t, data, [f("xco_d"), f("tip_xo")], ["x_co desired (tip on object)", "x_co"], ["-", "--"])
    axes[1].set(xlabel="time (s)", ylabel="m")
    made.append(_save(fig, out, "ge_fig4_tracking.png"))
    fig, ax = plt.subplots(figsize=(7, 4))
    _lines(ax, t, data, [f("lambda_d"), f("lambda")], ["lambda_d", "lambda"], ["-", "-"])
    ax.set(xlabel="time (s)", ylabel="contact force (N)", title=f"{title}: contact force (fig. 5)")
    made.append(_save(fig, out, "ge_fig5_force.png"))
    fig, ax = plt.subplots(figsize=(7, 4))
    _lines(ax, t, data, [f("tau[1]"), f("tau[2]"), f("f2")], ["tau1 (N.m)", "tau2 (N.m)", "f2 (N)"])
    ax.set(xlabel="time (s)", ylabel="command", title=f"{title}: actuator commands (fig. 6)")
    made.append(_save(fig, out, "ge_fig6_commands.png"))
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    _lines(axes[0], t, data, [f("e[1]"), f("e[2]")], ["e1", "e2"])
    axes[0].set(ylabel="joint error (rad)", title=f"{title}: joint errors and Lyapunov function")
    if f("V") is not None:
        axes[1].semilogy(t, np.maximum(data[f("V")], 1e-12))
        axes[1].grid(True, which="both", alpha=0.3)
    axes[1].set(xlabel="time (s)", ylabel="V, eq. (43)")
    made.append(_save(fig, out, "ge_errors_lyapunov.png"))
    return made


FIGURE_SETS.append(("ge2000", _is_ge, _ge))
from .papers.ge2000.figures import register as _register_ge_rbf  # noqa: E402  (RBF figures 7-12)
_register_ge_rbf(FIGURE_SETS)


def _generic(data, columns, out: Path, title: str) -> list[Path]:
    plt = _plt()
    t = data["time"]
    made = []
    groups: dict[str, list[str]] = {}
    for c in columns:
        if c != "time":
            groups.setdefault(c.split(".", 1)[0], []).append(c)
    for comp, cols in groups.items():
        fig, ax = plt.subplots(figsize=(7, 4))
        for c in cols[:12]:
            ax.plot(t, data[c], label=c.split(".", 1)[1], lw=1)
        ax.set(xlabel="time (s)", title=f"{title}: {comp}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        made.append(_save(fig, out, f"{comp}.png"))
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


def plot_run(run_dir: str | Path, *, out_dir: str | Path | None = None, overwrite: bool = False,
             notes: list[str] | None = None) -> list[Path]:
    """Write the figures of a run folder; returns the PNG paths.

    The run is read with :func:`armcosim.results.load` (a run that failed, was
    interrupted or never finished is plotted, marked "partial" in the titles, with a
    note in ``notes``).  The plots folder follows the output policy of
    :mod:`armcosim.outputs`: PNGs already there are kept unless ``overwrite``.
    """
    from .outputs import OutputError, prepare_output_dir
    from .results import load

    run_dir = Path(run_dir)
    res = load(run_dir)
    data = res.data
    columns = list(data.dtype.names)
    if len(data) == 0:
        raise OutputError(run_dir, f"the run recorded no rows (status {res.status}); nothing to plot")
    title = run_dir.name
    if res.partial:
        why = "never finished" if res.never_finished else res.status
        title = f"{title} (partial: {why}, to t = {data['time'][-1]:.6g} s)"
        if notes is not None:
            notes.append(f"{run_dir}: partial run ({why}): {res.error or 'no message'}; plotting the "
                         f"{len(data)} rows up to t = {data['time'][-1]:.9g} s")
    out = Path(out_dir) if out_dir else run_dir / "plots"
    if not out_dir and out.is_symlink():       # the folder we create: never one planted in the run folder
        raise OutputError(out, "is a symbolic link, not a folder armcosim made; refusing to write through it "
                               "(remove it, or give --out)")
    existing = sorted(p.name for p in out.glob("*.png")) if out.is_dir() else []
    lock = prepare_output_dir(out, existing=existing, overwrite=overwrite, what="plots folder")
    made = []
    try:
        for _, detect, maker in FIGURE_SETS:
            if detect(columns):
                made += maker(data, columns, out, title)
        if _is_fotouhi(columns):
            made += _fotouhi(data, columns, out, title, _true_value_curves(run_dir, columns),
                             estimates_figure=_scenario_metadata(run_dir).get("estimates_figure", 3))
        if not made:
            made += _generic(data, columns, out, title)
    finally:
        lock.release()
    return made


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("plot", help="write PNG figures of a run folder",
                              description="Write PNG figures (the paper's figures where they apply) "
                                          "of the results of 'armcosim run --out DIR'.")
    p.add_argument("run_dir", help="folder written by 'armcosim run --out'")
    p.add_argument("--out", help="where to write the PNGs (default RUN_DIR/plots)")
    p.add_argument("--overwrite", action="store_true", help="replace PNGs the plots folder already holds")


def run(args: argparse.Namespace) -> int:
    notes: list[str] = []
    for path in plot_run(args.run_dir, out_dir=args.out, overwrite=args.overwrite, notes=notes):
        print(path)
    for note in notes:
        print(f"armcosim plot: note: {note}", file=sys.stderr)
    return 0
