"""Case 1 end to end: the co-simulation (three FMUs, h = 1 ms) against the monolithic reference.

Fotouhi case 1 (``scenarios/fotouhi_case1.toml``, 12 566 communication steps) is run

* through our master with the three pythonfmu FMUs (plant, trajectory, controller),
* through our master with the C plant ``TwoLinkArmC`` (``scenarios/fotouhi_case1_cplant.toml``)
  and the same Python trajectory and controller, when ``TwoLinkArmC.fmu`` can be built,
* as the monolithic scipy reference of the same closed loop (``armcosim.reference``:
  one ODE, DOP853, rtol 1e-10, sampled on the same 1 ms grid),

interleaved in one process, ``--repeats`` times each; every figure is a median.  For the
co-simulations the wall time of ``Execution.run`` is split with the run metadata into the
time spent inside each FMU's calls (``components.<name>.time_s``: ctypes call, pythonfmu's
C++ layer and the slave's Python code) and the master's own time (the rest of the loop).
``total`` also counts loading the scenario, resolving it against the modelDescriptions and
instantiating the FMUs.  The ratio that the target refers to is
``co-simulation run / reference`` (both without loading: the reference time is
``reference.simulate``, the co-simulation time is ``Execution.run``).

Peak memory is the ``ru_maxrss`` of a fresh interpreter that runs case 1 once with the
Python FMUs (imports, FMU extraction, the whole recording).

The FMUs are built from the current sources into a temporary folder first (``--fmu-dir``
uses prebuilt ones instead).

Run: ``python3 benchmarks/bench_case1.py [--repeats 5] [--stop 12.566]``.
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

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
CASE1 = SCENARIOS / "fotouhi_case1.toml"
CASE1_C = SCENARIOS / "fotouhi_case1_cplant.toml"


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
    return (out / "TwoLinkArmC.fmu").is_file()


def cosim_once(scenario: Path, stop: float | None, fmu_dir: Path) -> dict:
    from armcosim.master import Execution, check_scenario

    t0 = time.perf_counter()
    system = check_scenario(scenario, stop=stop, fmu_path=[fmu_dir])
    with Execution(system, progress=False) as ex:
        t1 = time.perf_counter()
        result = ex.run()
    total = time.perf_counter() - t0
    md = result.metadata
    out = {"total": total, "setup": t1 - t0, "run": md["wall_time_s"], "master": md["master_time_s"],
           "n": md["experiment"]["n_steps"], "p_hat": [float(result.data[f"controller.p_hat[{k}]"][-1]) for k in (1, 2)]}
    for name, c in md["components"].items():
        out[name] = c["time_s"]
    return out


def reference_once(stop: float | None, fmu_dir: Path) -> dict:
    from armcosim import reference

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
print(json.dumps({"maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                  "rows": len(r.data), "columns": len(r.columns)}))
"""


def peak_memory(fmu_dir: Path) -> dict:
    p = subprocess.run([sys.executable, "-c", PEAK, str(CASE1), str(fmu_dir)], capture_output=True, text=True,
                       check=True, timeout=600)
    return json.loads(p.stdout.strip().splitlines()[-1])


def med(rows: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--stop", type=float, default=None, help="stop time (s); default: the scenario's (12.566)")
    ap.add_argument("--fmu-dir", type=Path, default=None, help="use these prebuilt FMUs instead of building")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures to this file")
    args = ap.parse_args(argv)
    import logging
    logging.getLogger("armcosim").setLevel(logging.ERROR)

    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="armcosim-bench-") as tmp:
        fmu_dir = args.fmu_dir or Path(tmp)
        has_c = (fmu_dir / "TwoLinkArmC.fmu").is_file() if args.fmu_dir else build_fmus(fmu_dir)
        has_c = has_c and CASE1_C.is_file()
        # warm-up: imports, FMU extraction, first instantiation (not measured)
        cosim_once(CASE1, 0.01, fmu_dir)
        if has_c:
            cosim_once(CASE1_C, 0.01, fmu_dir)
        reference_once(0.01, fmu_dir)
        py, cp, ref = [], [], []
        for _ in range(args.repeats):
            py.append(cosim_once(CASE1, args.stop, fmu_dir))
            ref.append(reference_once(args.stop, fmu_dir))
            if has_c:
                cp.append(cosim_once(CASE1_C, args.stop, fmu_dir))
        mem = peak_memory(fmu_dir)
    n = py[0]["n"]
    print(f"case 1: {n} steps of 1 ms, {args.repeats} repeats (medians), interleaved; load average after: "
          f"{' '.join(Path('/proc/loadavg').read_text().split()[:3]) if Path('/proc/loadavg').exists() else 'n/a'}")
    print(f"{'':34s}{'run s':>9s}{'µs/step':>10s}{'total s':>10s}{'/ ref':>8s}")
    r_ref = med(ref, "run")
    figures = {"machine": machine(), "n_steps": n, "repeats": args.repeats, "reference_s": r_ref}
    print(f"{'monolithic reference (DOP853)':34s}{r_ref:9.3f}{1e6 * r_ref / n:10.1f}{med(ref, 'total'):10.3f}{1.0:8.2f}")
    for label, rows, key in (("co-simulation, Python FMUs", py, "python"), ("co-simulation, C plant", cp, "cplant")):
        if not rows:
            continue
        run = med(rows, "run")
        print(f"{label:34s}{run:9.3f}{1e6 * run / n:10.1f}{med(rows, 'total'):10.3f}{run / r_ref:8.2f}")
        parts = {name: med(rows, name) for name in ("plant", "trajectory", "controller", "master")}
        print("    per step: " + ", ".join(f"{k} {1e6 * v / n:.1f} µs" for k, v in parts.items())
              + f"; setup (load, resolve, instantiate) {med(rows, 'setup'):.3f} s")
        figures[key] = {"run_s": run, "us_per_step": 1e6 * run / n, "ratio_to_reference": run / r_ref,
                        "total_s": med(rows, "total"), **{f"{k}_us_per_step": 1e6 * v / n for k, v in parts.items()}}
    if not cp:
        print("co-simulation, C plant: skipped (TwoLinkArmC.fmu or scenarios/fotouhi_case1_cplant.toml missing)")
    d = [abs(a - b) for a, b in zip(py[0]["p_hat"], ref[0]["p_hat"])]
    print(f"final estimates: co-simulation {py[0]['p_hat']}, reference {ref[0]['p_hat']} (|difference| "
          f"{max(d):.2e} kg, the O(h) zero-order-hold effect)")
    print(f"peak memory of case 1 in a fresh process: {mem['maxrss_mb']:.0f} MB (ru_maxrss; target < 300 MB), "
          f"{mem['rows']} rows x {mem['columns']} columns recorded")
    print("targets: Python FMUs / reference <= 1.0: "
          + ("met" if figures["python"]["ratio_to_reference"] <= 1.0 else "NOT met")
          + ("; C plant / reference <= 0.6: " + ("met" if figures["cplant"]["ratio_to_reference"] <= 0.6 else "NOT met")
             if cp else ""))
    figures["peak_memory_mb"] = mem["maxrss_mb"]
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
