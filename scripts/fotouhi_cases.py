#!/usr/bin/env python3
"""Run every Fotouhi case through the FMUs and the reference; print the tables of
docs/paper-notes.md ("Our runs against the paper's claims").

Usage: ``python3 scripts/fotouhi_cases.py [--step H]`` (FMUs from build/fmus or
ARMCOSIM_FMU_PATH; about 30 s).
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import armcosim
from armcosim.papers.fotouhi1999 import reference
from armcosim.papers.fotouhi1999.metrics import fotouhi_summary, true_values

ROOT = Path(__file__).resolve().parents[1]
CASES = ("case1", "case2", "case3", "case4a", "case4b", "case5")


def truth_of(setup: reference.FotouhiSetup) -> dict:
    """True m_a, m_b per interval (slot -> [(time, value), ...]). Intervals start at every
    event (of either mass): settling is measured after each disturbance, also for the
    parameter whose true value did not change."""
    events = [(t, var, value) for t, role, var, value in setup.events if role == "plant"]
    truth = true_values(setup.plant, events, ("m_a", "m_b"), t0=setup.start, split="any")
    return {"p_hat[1]": truth["m_a"], "p_hat[2]": truth["m_b"]}


def ellipse_of(setup: reference.FotouhiSetup) -> dict:
    """The desired path's ellipse (eq. 36) of the trajectory component."""
    return {k: setup.trajectory[k] for k in ("y0", "z0", "a", "b", "theta")}


def fmt(x, digits=3):
    if isinstance(x, float) and math.isnan(x):
        return "not within"
    return f"{x:.{digits}g}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--step", type=float, default=None)
    args = ap.parse_args()
    rows = []
    extra = {}
    for case in CASES:
        path = ROOT / "scenarios" / f"fotouhi_{case}.toml"
        scenario = armcosim.load_scenario(path, step=args.step)     # read once: the run, the reference, the truth
        setup = reference.load_setup(scenario)
        truth = truth_of(setup)
        res = armcosim.run_scenario(scenario)
        d = res.data
        s = fotouhi_summary(d, truth=truth, ellipse=ellipse_of(setup))
        ref = reference.columns(reference.simulate(setup), setup)
        extra[case] = {"data": d, "truth": truth}
        rows.append((case, s, ref, res))
    print("| case | final m̂_a (co-sim / ref) | final m̂_b (co-sim / ref) | true at end | 5 % settling m̂_a, m̂_b (s, per interval) | 2 % settling m̂_a, m̂_b (s) | max abs e after 1 s (rad) | peak abs e (rad) | peak abs τ (N.m) | max path deviation (mm) | resets |")
    print("|" + " --- |" * 11)
    for case, s, ref, res in rows:
        tr = {k: v[-1][1] for k, v in extra[case]["truth"].items()}
        s5 = "; ".join(", ".join(fmt(x) for x in s["settling_5pct"][k]) for k in ("p_hat[1]", "p_hat[2]"))
        s2 = "; ".join(", ".join(fmt(x) for x in s["settling_2pct"][k]) for k in ("p_hat[1]", "p_hat[2]"))
        print(f"| {case} | {s['final']['p_hat[1]']:.4f} / {ref['controller.p_hat[1]'][-1]:.4f} "
              f"| {s['final']['p_hat[2]']:.4f} / {ref['controller.p_hat[2]'][-1]:.4f} "
              f"| ({tr['p_hat[1]']:g}, {tr['p_hat[2]']:g}) | {s5} | {s2} "
              f"| {max(s['max_abs_e_after_1s']):.2e} | {max(s['max_abs_e']):.2e} "
              f"| {max(s['peak_abs_tau']):.1f} | {s['max_path_deviation_m'] * 1e3:.3f} | {s['resets']} |")
    # case 1 vs case 3: parameter error norm |Φ| (not e_Φ, which Γ(t) itself shrinks)
    print()
    print("| t (s) | abs Φ case 1 (kg) | abs Φ case 3 (kg) | e_Φ case 1 | e_Φ case 3 |")
    print("| --- | --- | --- | --- | --- |")
    d1, d3 = extra["case1"]["data"], extra["case3"]["data"]
    # no payload events in cases 1 and 3: the true values are the start values
    m1, m3 = ([extra[c]["truth"][k][0][1] for k in ("p_hat[1]", "p_hat[2]")] for c in ("case1", "case3"))
    for tt in (0.5, 1.0, 2.0, 4.0, 8.0, 12.566):
        i = int(np.searchsorted(d1["time"], tt - 1e-9))
        n1 = math.hypot(d1["controller.p_hat[1]"][i] - m1[0], d1["controller.p_hat[2]"][i] - m1[1])
        n3 = math.hypot(d3["controller.p_hat[1]"][i] - m3[0], d3["controller.p_hat[2]"][i] - m3[1])
        print(f"| {tt:g} | {n1:.2e} | {n3:.2e} | {d1['controller.e_Phi'][i]:.2e} | {d3['controller.e_Phi'][i]:.2e} |")


if __name__ == "__main__":
    main()
