"""Figures 3-10 and 13 of Fotouhi et al. (1999) for a run of the adaptive computed-torque loop.

For a run with a controller reporting ``p_hat[k]`` and ``tau[i]``, a plant with ``phi[i]``
and ``tip_y``, a trajectory with ``phi_d[i]``: estimates against the true payload, torques,
angle and rate errors, desired vs actual angles and rates, the tip path in the yz plane,
e_x and e_Φ on a log scale and Γ(t) when it varies. Files have neutral names
(``estimates.png`` ...); the title names the paper's figure where the paper shows the case
that ran (:data:`PAPER_FIGURES`, from the scenario's ``[metadata].estimates_figure``).
"""
from __future__ import annotations

import json
from pathlib import Path

from ..._lazy import np  # numpy on first use (the CLI start-up imports this module)

from ...figures import FigureSet, find_column, plot_lines, pyplot, save_figure
from ...overlay import axis_label, figure_title
from ...errors import ArmCosimError
from ...safeio import read_regular
from .metrics import true_values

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


#: Paper figure numbers by the scenario's ``[metadata].estimates_figure``: which figures of
#: the paper show this case. Case 1 (estimates in fig. 3) is the only case the paper shows
#: with torques, errors, angles, tip path and norms (figs. 4-10); case 3 (fig. 12) adds Γ(t)
#: (fig. 13). Other cases: only their estimates figure; the rest carry no figure number.
PAPER_FIGURES = {3: {"estimates": 3, "torques": 4, "angle_errors": 5, "rate_errors": 6, "angles": 7, "rates": 8,
                     "tip_path": 9, "error_norms": 10},
                 12: {"estimates": 12, "gamma": 13}}


def _units(run_dir: Path | None) -> dict:
    if run_dir is None:
        return {}
    try:
        units = json.loads(read_regular(Path(run_dir) / "run.json", "run.json")).get("units", {})
    except (OSError, ValueError):
        return {}
    return units if isinstance(units, dict) else {}


def _fotouhi(data, columns, out: Path, title: str, true_values: dict, *,
             estimates_figure: int = 3, units: dict | None = None, ephi_note: str | None = None) -> list[Path]:
    """The paper's figures, neutral file names (``estimates.png`` ...), the paper's figure
    number in the title where the paper shows this case; a figure none of whose columns was
    recorded is not drawn."""
    plt = pyplot()
    t = data["time"]
    made = []
    units = units or {}
    f = lambda s: find_column(columns, s)
    numbers = dict(PAPER_FIGURES.get(estimates_figure, {}))
    numbers.setdefault("estimates", estimates_figure)

    def subject(key: str, what: str) -> str:
        n = numbers.get(key)
        return f"{what} (Fotouhi 1999 fig. {n})" if n else what

    def unit_of(cols, default: str = "") -> str:
        found = [units.get(c) for c in cols if c is not None and units.get(c)]
        return found[0] if found else default

    est = [c for c in columns if ".p_hat[" in c]
    # slots that change over the run are the estimated ones
    moving = [c for c in est if np.ptp(data[c]) > 0] or est[:2]
    names = {"p_hat[1]": "m_a", "p_hat[2]": "m_b", "p_hat[3]": "m1", "p_hat[4]": "m2",
             "p_hat[5]": "I1", "p_hat[6]": "I2"}
    if moving:
        fig, ax = plt.subplots(figsize=(7, 4))
        for c in moving:
            short = c.split(".", 1)[1]
            line, = ax.plot(t, data[c], label=f"estimated {names.get(short, short)}")
            if short in true_values:
                ax.plot(t, true_values[short](t), "--", color=line.get_color(), lw=0.9,
                        label=f"true {names.get(short, short)}")
        ax.set(xlabel=axis_label("time", "s"), ylabel=axis_label("estimate", unit_of(moving, "kg")),
               title=figure_title(subject("estimates", "parameter estimates"), title))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        made.append(save_figure(fig, out, "estimates.png"))

    for key, cols, quantity, labels, unit in (
            ("torques", ["tau[1]", "tau[2]"], "torque", ["tau1", "tau2"], "N.m"),
            ("angle_errors", ["e[1]", "e[2]"], "angle error", ["e1", "e2"], "rad"),
            ("rate_errors", ["de[1]", "de[2]"], "rate error", ["de1", "de2"], "rad/s")):
        found = [f(c) for c in cols]
        if not any(found):
            continue
        fig, ax = plt.subplots(figsize=(7, 4))
        plot_lines(ax, t, data, found, labels)
        ax.set(xlabel=axis_label("time", "s"), ylabel=axis_label(quantity, unit_of(found, unit)),
               title=figure_title(subject(key, quantity + "s"), title))
        made.append(save_figure(fig, out, f"{key}.png"))

    for key, act, des, quantity, unit in (("angles", "phi", "phi_d", "angle", "rad"),
                                          ("rates", "dphi", "dphi_d", "rate", "rad/s")):
        found = [f(f"{des}[1]"), f(f"{act}[1]"), f(f"{des}[2]"), f(f"{act}[2]")]
        if not any(found):
            continue
        fig, ax = plt.subplots(figsize=(7, 4))
        plot_lines(ax, t, data, found, [f"{des}1 desired", f"{act}1", f"{des}2 desired", f"{act}2"],
                   ["-", "--", "-", "--"])
        ax.set(xlabel=axis_label("time", "s"), ylabel=axis_label(quantity, unit_of(found, unit)),
               title=figure_title(subject(key, f"desired and actual {quantity}s"), title))
        made.append(save_figure(fig, out, f"{key}.png"))

    yd, zd, y, z = f("y_d"), f("z_d"), f("tip_y"), f("tip_z")
    if None not in (yd, zd, y, z):
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
        axes[0].plot(data[yd], data[zd], "-", lw=2, label="desired")
        axes[0].plot(data[y], data[z], "--", lw=1, label="actual")
        axes[0].set(xlabel=axis_label("y", unit_of([y], "m")), ylabel=axis_label("z", unit_of([z], "m")),
                    title="tip path", aspect="equal")
        axes[0].grid(True, alpha=0.3)
        axes[0].legend(fontsize=8)
        dev = np.hypot(data[y] - data[yd], data[z] - data[zd]) * 1e3
        axes[1].semilogy(t, np.maximum(dev, 1e-6))          # floor 1 nm: t = 0 starts exactly on the path
        axes[1].set(xlabel=axis_label("time", "s"), ylabel=axis_label("|tip - desired|", "mm"),
                    title="tip deviation")
        axes[1].grid(True, which="both", alpha=0.3)
        fig.suptitle(figure_title(subject("tip_path", "tip path"), title), fontsize=11)
        made.append(save_figure(fig, out, "tip_path.png"))

    norms = [(c, lab) for c, lab in ((f("e_x"), "e_x = x' Omega x"), (f("e_Phi"), "e_Phi = Phi' Gamma^-1 Phi"))
             if c is not None and not (ephi_note and lab.startswith("e_Phi"))]
    if norms:
        fig, ax = plt.subplots(figsize=(7, 4))
        if ephi_note:           # not the plant's truth: left out, and said so on the figure
            ax.text(0.01, 0.01, f"e_Phi left out: {ephi_note}", transform=ax.transAxes, fontsize=6,
                    va="bottom", wrap=True)
        for c, lab in norms:
            yv = data[c]
            floor = 1e-9 * max(float(np.max(yv)), 1e-300)   # e_x(0) = 0 when starting on the path
            ax.semilogy(t, np.maximum(yv, floor), label=lab)
        ax.set(xlabel=axis_label("time", "s"), ylabel=axis_label("norm", unit_of([c for c, _ in norms])),
               title=figure_title(subject("error_norms", "error norms"), title))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        made.append(save_figure(fig, out, "error_norms.png"))

    gam = [c for c in columns if ".gamma[" in c and np.ptp(data[c]) > 0]
    if gam:
        fig, ax = plt.subplots(figsize=(7, 4))
        plot_lines(ax, t, data, gam, [c.split(".", 1)[1] for c in gam])
        ax.set(xlabel=axis_label("time", "s"), ylabel=axis_label("Gamma", unit_of(gam)),
               title=figure_title(subject("gamma", "adaptation gain Gamma(t)"), title))
        made.append(save_figure(fig, out, "gamma.png"))
    return made


def _run_setup(run_dir: Path):
    """The Fotouhi loop a run ran: the scenario its run.json records (text and overrides, with
    the FMUs that ran: :func:`armcosim.provenance.rerun_scenario`), else the scenario file it
    names; ``None`` if neither can be read (or it is not a Fotouhi loop)."""
    from ...errors import ScenarioError
    from ...provenance import rerun_scenario
    from ...scenario import load_scenario
    from .reference import load_setup

    meta_path = run_dir / "run.json"
    if not meta_path.is_file():
        return None
    try:
        try:
            scenario = rerun_scenario(meta_path)
        except ScenarioError:             # recorded before run.json held the text, or an FMU changed
            meta = json.loads(read_regular(meta_path, "run.json"))
            sc = meta.get("scenario")
            path = sc.get("path") if isinstance(sc, dict) else meta.get("scenario_path") or sc
            ov = meta.get("overrides") or {}
            scenario = load_scenario(path, stop=ov.get("stop"), step=ov.get("step"), set=ov.get("set"),
                                     fmu_path=ov.get("fmu_path"))
        return load_setup(scenario)
    except (ArmCosimError, OSError, ValueError, TypeError, AttributeError, KeyError):
        return None


def _true_value_curves(run_dir: Path, columns) -> dict:
    """Piecewise-constant true m_a, m_b of the plant across the run's events
    (:func:`~armcosim.papers.fotouhi1999.metrics.true_values`)."""
    setup = _run_setup(Path(run_dir))
    if setup is None:
        return {}
    events = [(t, var, value) for t, role, var, value in setup.events if role == "plant"]
    truth = true_values(setup.plant, events, ("m_a", "m_b"), t0=setup.start)
    curves = {}
    for slot, name in (("p_hat[1]", "m_a"), ("p_hat[2]", "m_b")):
        def curve(t, changes=truth[name]):
            out = np.full_like(t, changes[0][1], dtype=float)
            for t0, v in changes[1:]:
                out[t >= t0 - 1e-12] = v
            return out
        curves[slot] = curve
    return curves


def _ephi_note(run_dir: Path | None, columns) -> str | None:
    """Why the run's e_Phi is not measured against the plant's truth (``sweep_metrics.ephi_unavailable``),
    from its run.json; None when it is, or for a run recorded before parameter connections."""
    from .sweep_metrics import ephi_unavailable

    col = next((c for c in columns if c.endswith(".e_Phi")), None)
    if run_dir is None or col is None:
        return None
    try:
        meta = json.loads(read_regular(Path(run_dir) / "run.json", "run.json"))
        links = meta["parameter_connections"]
        c = col[:-len(".e_Phi")]
        params = meta["parameters"][c]
        est = [k for k in range(1, 11) if params.get(f"estimate[{k}]") is True]
        return ephi_unavailable(c, est, [lk["to"] for lk in links])
    except (ArmCosimError, OSError, ValueError, TypeError, KeyError):
        return None


def fotouhi_figures(data, columns, out_dir: Path, title: str, run_dir: Path) -> list[Path]:
    """Write the paper's figures of a run; returns the PNG paths."""
    return _fotouhi(data, columns, out_dir, title, _true_value_curves(run_dir, columns),
                    estimates_figure=_scenario_metadata(run_dir).get("estimates_figure", 3),
                    units=_units(run_dir), ephi_note=_ephi_note(run_dir, columns))


FIGURES = (FigureSet("fotouhi1999", is_fotouhi, fotouhi_figures),)
