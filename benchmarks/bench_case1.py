"""Case 1 end to end: the co-simulation against the efficient monolithic solve, side by side.

Fotouhi case 1 (``scenarios/fotouhi_case1.toml``, 12 566 communication steps of 1 ms) is run

* as the **efficient reference** (``armcosim.papers.fotouhi1999.reference_fast``: one ODE, DOP853, rtol 1e-10,
  atol 1e-12, resets as events, outputs computed over the grid with numpy) -- the anchor:
  what a user who weighs co-simulation against one monolithic solve would write;
* as the project reference (``armcosim.papers.fotouhi1999.reference``, the test oracle: the same solve, the
  outputs sampled one grid point at a time);
* through our master with the three pythonfmu FMUs, stepped by the master's compiled loop (the default
  since issue 29) and by its Python loop (``ARMCOSIM_FASTLOOP=0``), whose rows must be bit-identical;
* with the C plant ``TwoLinkArmC`` (``scenarios/fotouhi_case1_cplant.toml``);
* with all three blocks native (``scenarios/fotouhi_case1_native.toml``: TwoLinkArmC,
  EllipseTrajectoryC, AdaptiveComputedTorqueC), stepped by the master's compiled loop
  (``armcosim.master.fastloop``), and the same with the Python loop (``ARMCOSIM_FASTLOOP=0``),
  whose rows must be bit-identical;
* and, when ecospy can be loaded (in a subprocess with the tbb wheel's libtbb on
  LD_LIBRARY_PATH), Ecos' C++ master on the three native FMUs with the wiring Ecos can
  execute (``fotouhi_case1_lag.toml``: no feedthrough resolved at communication points),
  next to our master on the same FMUs and wiring with Ecos' semantics (``jacobi-sampled``),
  recording only the final estimate like Ecos ("lean").

interleaved in one process, ``--repeats`` times each; every figure is a median and every
ratio is to the efficient reference measured in the same run. For the co-simulations the
time is ``Execution.run`` (the stepping loop with recording; loading the scenario,
resolving it and instantiating the FMUs are the ``total`` column), split with the run
metadata into the time inside each FMU's calls and the master's own time; for the
references it is ``simulate`` (``total`` adds reading the scenario).

Peak memory is the peak resident set (``VmHWM`` of ``/proc/self/status``) of a fresh interpreter
that runs case 1 once with the Python FMUs. (Not ``ru_maxrss``: Linux carries it across
``fork``/``execve``, so a child reports at least its parent's size at the fork; before 22 Dec 2026
this benchmark printed that, 177-241 MB, for a run that peaks at about 60 MB.) The FMUs are built from the current sources into a temporary folder first
(``--fmu-dir`` uses prebuilt ones instead).

Run: ``python3 benchmarks/bench_case1.py [--repeats 5] [--stop 12.566] [--no-ecos]``.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
CASE1 = SCENARIOS / "fotouhi_case1.toml"
CASE1_C = SCENARIOS / "fotouhi_case1_cplant.toml"
CASE1_NATIVE = SCENARIOS / "fotouhi_case1_native.toml"
CASE1_LAG = SCENARIOS / "fotouhi_case1_lag.toml"
NATIVE = {"TwoLinkArm": "TwoLinkArmC", "EllipseTrajectory": "EllipseTrajectoryC",
          "AdaptiveComputedTorque": "AdaptiveComputedTorqueC"}


def machine() -> str:
    model = "unknown CPU"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    load = "n/a"
    with contextlib.suppress(OSError):
        load = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    return (f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"{platform.system()} {platform.release()}; load average {load}")


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def build_fmus(out: Path) -> bool:
    """Build the Python FMUs (and the C plant if possible) into ``out``; True if the C plant exists."""
    with contextlib.redirect_stdout(io.StringIO()):
        if _load("build_fmus").main(["--out", str(out), "--quiet"]) != 0:
            raise SystemExit("build_fmus.py failed")
        if (ROOT / "build_c_fmus.py").exists():
            try:
                _load("build_c_fmus").build_c_fmus(out)
            except Exception as e:  # noqa: BLE001 - no compiler: benchmark the Python FMUs only
                print(f"(C plant not built: {e})", file=sys.stderr)
    return all((out / f"{m}.fmu").is_file() for m in NATIVE.values())


def cosim_once(scenario: Path, stop: float | None, fmu_dir: Path, fastloop: bool = True) -> dict:
    """One run through our master; ``fastloop=False``: the Python stepping loop (ARMCOSIM_FASTLOOP=0)."""
    from armcosim.master import Execution, check_scenario

    old = os.environ.get("ARMCOSIM_FASTLOOP")
    os.environ["ARMCOSIM_FASTLOOP"] = "1" if fastloop else "0"
    try:
        t0 = time.perf_counter()
        system = check_scenario(scenario, stop=stop, fmu_path=[fmu_dir])
        with Execution(system, progress=False) as ex:
            t1 = time.perf_counter()
            result = ex.run()
        total = time.perf_counter() - t0
    finally:
        if old is None:
            os.environ.pop("ARMCOSIM_FASTLOOP", None)
        else:
            os.environ["ARMCOSIM_FASTLOOP"] = old
    md = result.metadata
    out = {"total": total, "setup": t1 - t0, "run": md["wall_time_s"], "master": md["master_time_s"],
           "loop": md.get("stepping_loop", "python"), "data": result.data,
           "n": md["experiment"]["n_steps"], "p_hat": [float(result.data[f"controller.p_hat[{k}]"][-1]) for k in (1, 2)]}
    for name, c in md["components"].items():
        out[name] = c["time_s"]
    return out


def reference_once(stop: float | None, fmu_dir: Path, module: str = "reference") -> dict:
    import importlib
    reference = importlib.import_module(f"armcosim.papers.fotouhi1999.{module}")

    t0 = time.perf_counter()
    setup = reference.load_setup(CASE1, fmu_path=fmu_dir, stop=stop)
    t1 = time.perf_counter()
    res = reference.simulate(setup)
    t2 = time.perf_counter()
    return {"total": t2 - t0, "run": t2 - t1, "n": len(res["time"]) - 1, "p_hat": [float(v) for v in res["p_hat"][-1]]}


PEAK = r"""
import json, resource, sys, time
from armcosim.master import run_scenario
r = run_scenario(sys.argv[1], fmu_path=[sys.argv[2]], progress=False)
try:    # this process's own peak (ru_maxrss would include the parent's size at the fork)
    hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:")) / 1024.0
except (OSError, StopIteration):
    hwm = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps({"maxrss_mb": hwm, "rows": len(r.data), "columns": len(r.columns)}))
"""


def peak_memory(fmu_dir: Path) -> dict:
    p = subprocess.run([sys.executable, "-c", PEAK, str(CASE1), str(fmu_dir)], capture_output=True, text=True,
                       check=True, timeout=600)
    return json.loads(p.stdout.strip().splitlines()[-1])


ECOS = r"""
import json, statistics, sys, time
sys.path.insert(0, sys.argv[1])
from armcosim.master import Execution, check_scenario
from hostlib import ecos_stepping_time
scen, lean, fmu_dir, repeats = sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5])
stop = None if sys.argv[6] == "None" else float(sys.argv[6])
def ours(path):
    system = check_scenario(path, fmu_path=[fmu_dir], algorithm="jacobi-sampled", stop=stop)
    with Execution(system, progress=False) as ex:
        return ex.run().metadata["wall_time_s"]
def ecos():
    system = check_scenario(scen, fmu_path=[fmu_dir], algorithm="jacobi-sampled", stop=stop)
    return ecos_stepping_time(system)[0], system.experiment.n_steps
ecos(); ours(lean)
e, o, ol = [], [], []
for _ in range(repeats):
    w, n = ecos(); e.append(w)
    o.append(ours(scen)); ol.append(ours(lean))
print(json.dumps({"n": n, "ecos": statistics.median(e), "ours": statistics.median(o),
                  "ours_lean": statistics.median(ol)}))
"""


def ecos_native(fmu_dir: Path, repeats: int, stop: float | None) -> dict | None:
    """Ecos (ecospy) and our master on the three native FMUs, lag wiring, in a subprocess
    (ecospy's library needs libtbb.so.12 on the loader path when the process starts)."""
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        from hostlib import with_tbb
    finally:
        sys.path.pop(0)
    with tempfile.TemporaryDirectory(prefix="armcosim-bench-ecos-") as tmp:
        text = CASE1_LAG.read_text()
        for py, c in NATIVE.items():
            text = text.replace(f'fmu = "{py}.fmu"', f'fmu = "{c}.fmu"')
        scen = Path(tmp) / "case1_lag_native.toml"
        scen.write_text(text)
        lean = Path(tmp) / "case1_lag_native_lean.toml"
        last = stop if stop is not None else 12.566
        lean.write_text(text.replace("[metadata]", '[output]\nvariables = ["controller.p_hat[1]"]\n'
                                     f"output_interval = {last!r}\n\n[metadata]"))
        env = with_tbb(None)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT / "src"), env.get("PYTHONPATH", "")) if p)
        p = subprocess.run([sys.executable, "-c", ECOS, str(ROOT / "tools"), str(scen), str(lean),
                            str(fmu_dir), str(repeats), repr(stop)], capture_output=True, text=True, env=env,
                           timeout=1800)
    if p.returncode != 0:
        print(f"(Ecos not measured: {p.stderr.strip().splitlines()[-1] if p.stderr.strip() else p.returncode})",
              file=sys.stderr)
        return None
    return json.loads(p.stdout.strip().splitlines()[-1])


def med(rows: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--stop", type=float, default=None, help="stop time (s); default: the scenario's (12.566)")
    ap.add_argument("--fmu-dir", type=Path, default=None, help="use these prebuilt FMUs instead of building")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures to this file")
    ap.add_argument("--no-ecos", action="store_true", help="skip the Ecos comparison")
    args = ap.parse_args(argv)
    import logging
    logging.getLogger("armcosim").setLevel(logging.ERROR)

    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="armcosim-bench-") as tmp:
        fmu_dir = args.fmu_dir or Path(tmp)
        has_c = (all((fmu_dir / f"{m}.fmu").is_file() for m in NATIVE.values()) if args.fmu_dir
                 else build_fmus(fmu_dir))
        runs = {"fast": [], "ref": [], "python": [], "python_py": [], "cplant": [], "native": [], "native_py": []}
        scen = {"python": CASE1, "python_py": CASE1, "cplant": CASE1_C, "native": CASE1_NATIVE,
                "native_py": CASE1_NATIVE}
        python_loop = ("python_py", "native_py")
        if not has_c:
            del runs["cplant"], runs["native"], runs["native_py"]
        # warm-up: imports, FMU extraction, first instantiation (not measured)
        for key in scen:
            if key in runs:
                cosim_once(scen[key], 0.01, fmu_dir, key not in python_loop)
        reference_once(0.01, fmu_dir)
        reference_once(0.01, fmu_dir, "reference_fast")
        for _ in range(args.repeats):
            runs["fast"].append(reference_once(args.stop, fmu_dir, "reference_fast"))
            runs["ref"].append(reference_once(args.stop, fmu_dir))
            for key in ("python", "python_py", "cplant", "native", "native_py"):
                if key in runs:
                    runs[key].append(cosim_once(scen[key], args.stop, fmu_dir, key not in python_loop))
        ecos = None if (args.no_ecos or not has_c) else ecos_native(fmu_dir, args.repeats, args.stop)
        mem = peak_memory(fmu_dir)
    n = runs["python"][0]["n"]
    r_fast = med(runs["fast"], "run")
    r_ref = med(runs["ref"], "run")
    print(f"case 1: {n} steps of 1 ms, {args.repeats} repeats (medians), interleaved; load average after: "
          f"{' '.join(Path('/proc/loadavg').read_text().split()[:3]) if Path('/proc/loadavg').exists() else 'n/a'}")
    print(f"{'':36s}{'run s':>9s}{'µs/step':>10s}{'total s':>10s}{'/ eff. ref':>12s}")
    figures = {"machine": machine(), "n_steps": n, "repeats": args.repeats, "efficient_reference_s": r_fast,
               "project_reference_s": r_ref}
    for label, key in (("efficient reference (DOP853)", "fast"), ("project reference (DOP853)", "ref")):
        rows = runs[key]
        print(f"{label:36s}{med(rows, 'run'):9.3f}{1e6 * med(rows, 'run') / n:10.1f}{med(rows, 'total'):10.3f}"
              f"{med(rows, 'run') / r_fast:12.2f}")
    for label, key in (("co-simulation, Python FMUs", "python"), ("  Python FMUs, Python loop", "python_py"),
                       ("co-simulation, C plant", "cplant"),
                       ("co-simulation, all native", "native"),
                       ("  all native, Python loop", "native_py")):
        rows = runs.get(key)
        if not rows:
            print(f"{label}: skipped (the C FMUs could not be built)")
            continue
        run = med(rows, "run")
        if key in ("native", "python", "cplant"):
            label += f" ({rows[0]['loop']} loop)"
        print(f"{label:36s}{run:9.3f}{1e6 * run / n:10.1f}{med(rows, 'total'):10.3f}{run / r_fast:12.2f}")
        parts = {name: med(rows, name) for name in ("plant", "trajectory", "controller", "master")}
        print("    per step: " + ", ".join(f"{k} {1e6 * v / n:.1f} µs" for k, v in parts.items())
              + f"; setup (load, resolve, instantiate) {med(rows, 'setup'):.3f} s")
        figures[key] = {"run_s": run, "us_per_step": 1e6 * run / n, "ratio_to_efficient_reference": run / r_fast,
                        "ratio_to_project_reference": run / r_ref,
                        "total_s": med(rows, "total"), **{f"{k}_us_per_step": 1e6 * v / n for k, v in parts.items()}}
    print(f"project reference / efficient reference: {r_ref / r_fast:.2f}")
    a, b = runs["python"][0]["data"], runs["python_py"][0]["data"]
    same = a.dtype == b.dtype and all(a[c].tobytes() == b[c].tobytes() for c in a.dtype.names)
    print(f"Python FMUs: {runs['python'][0]['loop']} loop rows bit-identical to the Python loop's: {same}; "
          f"Python loop / {runs['python'][0]['loop']} loop: {med(runs['python_py'], 'run') / med(runs['python'], 'run'):.2f}x")
    figures["python_loops_bit_identical"] = same
    if ecos:
        print(f"lag wiring, all native, stepping loop only ({ecos['n']} steps, medians of {args.repeats}):")
        for label, key in (("Ecos (ecospy), step(N)", "ecos"), ("ours, jacobi-sampled, lean", "ours_lean"),
                           ("ours, jacobi-sampled, all recorded", "ours")):
            v = ecos[key]
            print(f"    {label:36s}{v:9.3f} s {1e6 * v / ecos['n']:8.2f} µs/step {v / r_fast:8.3f} of eff. ref"
                  f"  {v / ecos['ecos']:6.2f}x Ecos")
        figures["ecos_native_lag"] = ecos
    elif not args.no_ecos:
        print("Ecos: skipped (ecospy could not be loaded, or no C FMUs)")
    d = [abs(a - b) for a, b in zip(runs["python"][0]["p_hat"], runs["fast"][0]["p_hat"])]
    print(f"final estimates: co-simulation {runs['python'][0]['p_hat']}, reference {runs['fast'][0]['p_hat']} "
          f"(|difference| {max(d):.2e} kg, the O(h) zero-order-hold effect)")
    if "native" in runs:
        same = runs["native"][0]["p_hat"] == runs["python"][0]["p_hat"]
        print(f"all-native final estimates identical to the Python FMUs': {same}")
        a, b = runs["native"][0]["data"], runs["native_py"][0]["data"]
        rows_same = a.dtype.names == b.dtype.names and all(np.array_equal(a[c], b[c]) for c in a.dtype.names)
        print(f"all native: compiled loop rows bit-identical to the Python loop's: {rows_same}; "
              f"Python loop / compiled loop: {med(runs['native_py'], 'run') / med(runs['native'], 'run'):.1f}x")
        figures["native_loops_bit_identical"] = rows_same
    print(f"peak memory of case 1 in a fresh process: {mem['maxrss_mb']:.0f} MB (VmHWM; target < 300 MB), "
          f"{mem['rows']} rows x {mem['columns']} columns recorded")
    goals = [("Python FMUs", "python", 1.0), ("C plant", "cplant", 0.7), ("all native", "native", 0.15)]
    print("goals against the efficient reference: " + "; ".join(
        f"{label} <= {g}: {figures[key]['ratio_to_efficient_reference']:.2f} "
        f"({'met' if figures[key]['ratio_to_efficient_reference'] <= g else 'NOT met'})"
        for label, key, g in goals if key in figures))
    figures["peak_memory_mb"] = mem["maxrss_mb"]
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
