"""The Fotouhi and Ge scenarios: the fixed step against ``algorithm = "adaptive"`` with Richardson extrapolation.

For each scenario (the pythonfmu FMUs of ``build/fmus``, built by ``python3 build_fmus.py``) two runs, both
with rows every 10 ms (``[output] output_interval = 0.01``):

* **fixed**: the scenario as written (Jacobi, h = 1 ms);
* **richardson**: ``algorithm = "adaptive"``, ``extrapolation = "richardson"``, ``step`` = the step
  resolution (default 0.1 ms), ``step_max`` = the output interval, ``rtol`` (atol = rtol * 1e-3).

Each is compared with the scenario's monolithic reference on the 10 ms rows: Fotouhi
(``reference_fast`` at rtol 1e-12, atol 1e-14): the final estimates of the estimated slots (relative) and
the final ``e_x``; Ge model-based (``reference_ge``) and Ge RBF (``reference_ge_rbf`` at rtol 1e-9, atol
1e-11): the largest ``|theta - ref|``, ``|lambda - ref|`` over the rows and the final ``p_hat`` (model-based)
or ``||G_hat||`` (RBF). For the richardson run the error estimate of ``run.json`` (``error_estimate`` at the
last row for final values, ``error_estimate_max`` for maxima) is set beside the true error: est/true is
``error_estimate / (ref - reported)`` for final values (sign included: 1 is exact) and
``error_estimate_max / max |ref - reported|`` for maxima. Then the figures the repository checks as the
papers' claims (``fotouhi_summary``; for Ge what tests/ge and tests/ge_rbf assert), for both runs.

doStep calls: fixed = components x steps; richardson = ``run.json`` ``adaptive.do_step_calls``. Wall time is
printed but is not the point (the machine is shared). ``--json FILE`` writes every figure.

Run: ``python3 benchmarks/bench_adaptive_scenarios.py [--only fotouhi_case1,ge_rbf] [--rtol 1e-6]
[--extra-rtol fotouhi_case1=1e-7] [--resolution 1e-4] [--json out.json]``. The full set takes about an hour on two
shared cores (the RBF scenario under richardson alone ~27 min); results in docs/paper-notes.md (issue 30).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import tempfile
import time
import traceback
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("fotouhi_case1", "fotouhi_case2", "fotouhi_case3", "fotouhi_case4a", "fotouhi_case4b",
             "fotouhi_case5", "ge_model_based", "ge_rbf")
INTERVAL = 0.01
#: co-simulation column -> Ge reference field (both controllers)
GE_COLUMNS = {"plant.theta[1]": "theta1", "plant.theta[2]": "theta2", "plant.lambda": "lambda",
              "plant.x": "x", "trajectory.x_d": "x_d", "controller.e[1]": "e1", "controller.e[2]": "e2",
              "controller.V": "V"}


# ----------------------------------------------------------------------------- scenario copies
def fixed_text(text: str) -> str:
    return text + f"\n[output]\noutput_interval = {INTERVAL!r}\n"


def richardson_text(text: str, *, resolution: float, rtol: float) -> str:
    lines = (f"step = {resolution!r}\nrtol = {rtol!r}\natol = {rtol * 1e-3!r}\nstep_max = {INTERVAL!r}\n"
             f'extrapolation = "richardson"')
    out, n = re.subn(r"^step = 0\.001\s*$", lines, text, count=1, flags=re.M)
    out, m = re.subn(r'^algorithm = "jacobi"\s*$', 'algorithm = "adaptive"', out, count=1, flags=re.M)
    if n != 1 or m != 1:
        raise SystemExit("bench_adaptive_scenarios: the scenario has no 'step = 0.001' / 'algorithm = \"jacobi\"' line")
    return fixed_text(out)


# ----------------------------------------------------------------------------- references
def _on_rows(ref_time: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Indices of the reference rows at the co-simulation's row times (to 1e-9 s)."""
    idx = np.searchsorted(ref_time, t - 1e-9)
    if not np.allclose(ref_time[idx], t, atol=1e-9, rtol=0):
        raise RuntimeError("reference and co-simulation rows do not share their times")
    return idx


def reference_of(name: str, path: Path) -> dict:
    """The monolithic reference of a scenario: ``{column: series}`` under co-simulation names."""
    if name.startswith("fotouhi"):
        from armcosim.papers.fotouhi1999 import reference, reference_fast
        setup = reference_fast.load_setup(path)
        res = reference_fast.simulate(setup, rtol=1e-12, atol=1e-14)
        return reference.columns(res, setup)
    from armcosim.papers.ge2000.setup import ge_inputs
    g = ge_inputs(path)
    if name == "ge_model_based":
        from armcosim.papers.ge2000.reference import reference_ge
        r = reference_ge(t_end=g.t_end, dt_output=INTERVAL, **g.kwargs)
        cols = {**GE_COLUMNS, **{f"plant.{f}": f for f in ("phi", "dphi", "ddphi", "dyn_residual")},
                **{f"controller.p_hat[{k}]": f"p_hat{k}" for k in range(1, 8)}}
    else:
        from armcosim.papers.ge2000.reference_rbf import rbf_setup, reference_ge_rbf
        r = reference_ge_rbf(t_end=g.t_end, dt_output=INTERVAL, rtol=1e-9, atol=1e-11, setup=rbf_setup(**g.kwargs))
        cols = {**GE_COLUMNS, "controller.G_hat_norm": "G_hat_norm", "controller.M_hat_norm": "M_hat_norm"}
    return {"time": r["time"], **{c: r[f] for c, f in cols.items()}}


# ----------------------------------------------------------------------------- errors
def errors(name: str, data, ref: dict, adaptive: dict | None) -> dict:
    """True errors of the main signals and (richardson) the estimate beside each."""
    idx = _on_rows(ref["time"], data["time"])
    est = (adaptive or {}).get("error_estimate", {})
    est_max = (adaptive or {}).get("error_estimate_max", {})
    out = {}

    def final(col: str, relative: bool) -> None:
        true = float(ref[col][idx[-1]] - data[col][-1])          # exact - reported
        scale = abs(float(ref[col][idx[-1]])) if relative else 1.0
        row = {"kind": "final rel" if relative else "final abs", "error": abs(true) / scale}
        if adaptive is not None and col in est:
            row["estimate"] = est[col] / scale
            row["est/true"] = est[col] / true if true != 0 else math.nan
        out[col] = row

    def maximum(col: str) -> None:
        diff = np.abs(np.asarray(ref[col])[idx] - data[col])
        row = {"kind": "max abs", "error": float(diff.max())}
        if adaptive is not None and col in est_max:
            row["estimate"] = est_max[col]
            row["est/true"] = est_max[col] / row["error"] if row["error"] else math.nan
        out[col] = row

    if name.startswith("fotouhi"):
        for col in sorted(c for c in ref if ".p_hat[" in c):
            final(col, True)
        final("controller.e_x", False)
    else:
        for col in ("plant.theta[1]", "plant.theta[2]", "plant.lambda"):
            maximum(col)
        for col in ([f"controller.p_hat[{k}]" for k in (1, 3)] if name == "ge_model_based"
                    else ["controller.G_hat_norm", "controller.M_hat_norm"]):
            final(col, True)
    return out


# ----------------------------------------------------------------------------- the papers' claims
def claims(name: str, path: Path, data) -> dict:
    """The figures the repository checks as the paper's claims, of one run."""
    t = data["time"]
    if name.startswith("fotouhi"):
        from armcosim.papers.fotouhi1999 import reference
        from armcosim.papers.fotouhi1999.metrics import fotouhi_summary, true_values
        setup = reference.load_setup(path)
        events = [(tt, var, value) for tt, role, var, value in setup.events if role == "plant"]
        truth = true_values(setup.plant, events, ("m_a", "m_b"), t0=setup.start, split="any")
        s = fotouhi_summary(data, truth={"p_hat[1]": truth["m_a"], "p_hat[2]": truth["m_b"]},
                            ellipse={k: setup.trajectory[k] for k in ("y0", "z0", "a", "b", "theta")})
        p = data["controller.resets"] if "controller.resets" in data.dtype.names else np.zeros(len(t))
        return {"final": s["final"], "settling_5pct": s["settling_5pct"], "settling_2pct": s["settling_2pct"],
                "max_abs_e_after_1s": max(s["max_abs_e_after_1s"]), "max_abs_e": max(s["max_abs_e"]),
                "peak_abs_tau": max(s["peak_abs_tau"]), "max_path_deviation_mm": 1e3 * s["max_path_deviation_m"],
                "resets": s.get("resets"),
                "reset_times": [round(float(t[i]), 6) for i in np.nonzero(np.diff(p))[0] + 1]}
    e = np.maximum(np.abs(data["controller.e[1]"]), np.abs(data["controller.e[2]"]))
    lam, V = data["plant.lambda"], data["controller.V"]
    after = 1.0 if name == "ge_model_based" else 2.0
    out = {f"max_abs_e_after_{after:g}s": float(e[t >= after].max()),
           "lambda_min": float(lam.min()), "lambda_max": float(lam.max()),
           "max_dV_per_row": float(np.max(np.diff(V))), "V_end_over_V0": float(V[-1] / V[0]),
           f"max_abs_x_minus_xd_after_{after:g}s": float(np.abs(data["plant.x"] - data["trajectory.x_d"])[t >= after].max()),
           }
    res = [f"plant.{f}" for f in ("phi", "dphi", "ddphi", "dyn_residual") if f"plant.{f}" in data.dtype.names]
    if res:
        out["max_abs_constraint_residual"] = float(max(np.abs(data[c]).max() for c in res))
    return out


def reference_claims(name: str, path: Path, ref: dict, t_rows: np.ndarray) -> dict:
    """:func:`claims` of the reference itself, on the same rows (resets: not counted here)."""
    idx = _on_rows(ref["time"], t_rows)
    cols = [c for c in ref if c != "time"]
    data = np.zeros(len(idx), dtype=[("time", float)] + [(c, float) for c in cols])
    data["time"] = ref["time"][idx]
    for c in cols:
        data[c] = np.asarray(ref[c])[idx]
    return claims(name, path, data)


# ----------------------------------------------------------------------------- one scenario
def run_one(name: str, text: str, path: Path, ref: dict, label: str) -> dict:
    from armcosim import run_scenario
    t0 = time.perf_counter()
    try:
        r = run_scenario(path, progress=False)
    except Exception as e:       # a refusal or failure is a finding: recorded with its message
        return {"run": label, "status": "failed", "message": f"{type(e).__name__}: {e}",
                "trace": traceback.format_exc(limit=3), "wall_s": time.perf_counter() - t0}
    wall = time.perf_counter() - t0
    a = r.metadata.get("adaptive")
    row = {"run": label, "status": "ok", "wall_s": wall, "rows": len(r.data)}
    if a is None:
        n_comp = len(re.findall(r"^\[components\.[A-Za-z_0-9]+\]\s*$", text, flags=re.M))
        steps = int(round((float(r.data["time"][-1]) - float(r.data["time"][0])) / 1e-3))
        row["do_step_calls"] = n_comp * steps
    else:
        row.update(do_step_calls=a["do_step_calls"], accepted=a["accepted"], rejected=a["rejected"],
                   h_min=a["h_min"], h_max=a["h_max"],
                   at_step_min_over_tolerance=a.get("accepted_at_step_min_over_tolerance"))
    row["errors"] = errors(name, r.data, ref, a)
    row["claims"] = claims(name, path, r.data)
    row["_time"] = np.asarray(r.data["time"])
    return row


def _fmt(x) -> str:
    if isinstance(x, float):
        return "nan" if math.isnan(x) else f"{x:.3g}"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    if isinstance(x, dict):
        return "{" + ", ".join(f"{k}: {_fmt(v)}" for k, v in x.items()) + "}"
    return str(x)


def report(name: str, runs: list[dict]) -> None:
    print(f"\n=== {name}")
    for r in runs:
        if r["status"] != "ok":
            print(f"  {r['run']}: FAILED after {r['wall_s']:.1f} s: {r['message']}")
            continue
        if r["run"] == "reference":
            print("  reference (the same rows) claims: " + _fmt(r["claims"]))
            continue
        extra = ""
        if "accepted" in r:
            extra = (f", accepted/rejected {r['accepted']}/{r['rejected']}, h {r['h_min'] * 1e3:.3g}.."
                     f"{r['h_max'] * 1e3:.3g} ms, at step_min over tol {r['at_step_min_over_tolerance']}")
        print(f"  {r['run']}: {r['do_step_calls']} doStep calls, {r['wall_s']:.1f} s{extra}")
        for col, e in r["errors"].items():
            s = f"    {col:>24} {e['kind']:>9} error {e['error']:.3g}"
            if "estimate" in e:
                s += f"  estimate {e['estimate']:.3g}  est/true {e['est/true']:.3g}"
            print(s)
        print("    claims: " + _fmt(r["claims"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", default=",".join(SCENARIOS), help="comma-separated scenario names")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--extra-rtol", default="", help="NAME=RTOL,...: one more richardson run at that rtol")
    ap.add_argument("--resolution", type=float, default=1e-4, help="richardson [experiment].step (s)")
    ap.add_argument("--no-fixed", action="store_true", help="only the richardson runs")
    ap.add_argument("--json", help="write every figure to this file")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    os.environ["ARMCOSIM_FMU_PATH"] = str(ROOT / "build" / "fmus") + (
        os.pathsep + os.environ["ARMCOSIM_FMU_PATH"] if os.environ.get("ARMCOSIM_FMU_PATH") else "")
    extra = {}
    for item in filter(None, args.extra_rtol.split(",")):
        k, v = item.split("=")
        extra.setdefault(k, []).append(float(v))
    results = {}
    with tempfile.TemporaryDirectory(prefix="armcosim-bench-adaptive-scenarios-") as tmpdir:
        tmp = Path(tmpdir)
        for name in args.only.split(","):
            src = ROOT / "scenarios" / f"{name}.toml"
            text = src.read_text()
            t0 = time.perf_counter()
            ref = reference_of(name, src)
            print(f"{name}: reference in {time.perf_counter() - t0:.1f} s", flush=True)
            variants = [] if args.no_fixed else [("fixed h = 1 ms", fixed_text(text))]
            for rtol in [args.rtol] + extra.get(name, []):
                variants.append((f"richardson rtol {rtol:g}",
                                 richardson_text(text, resolution=args.resolution, rtol=rtol)))
            runs = []
            for i, (label, body) in enumerate(variants):
                p = tmp / f"{name}-{i}.toml"
                p.write_text(body)
                runs.append(run_one(name, body, p, ref, label))
                print(f"  {label}: {runs[-1]['status']} in {runs[-1]['wall_s']:.1f} s", flush=True)
            ok = [r for r in runs if r["status"] == "ok"]
            if ok:
                runs.append({"run": "reference", "status": "ok",
                             "claims": reference_claims(name, src, ref, ok[0]["_time"])})
            for r in runs:
                r.pop("_time", None)
            results[name] = runs
            report(name, runs)
            if args.json:          # complete after every scenario (a later failure keeps the earlier ones)
                Path(args.json).write_text(json.dumps({"argv": argv, "rtol": args.rtol, "resolution": args.resolution,
                                                       "results": results}, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
