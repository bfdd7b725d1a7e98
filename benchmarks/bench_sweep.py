"""Sweep scaling: the same case-1 sweep serially, on a 2-process pool and on a dask LocalCluster of 2.

The sweep is ``--runs`` draws of the payload (``plant.m_b = normal(2, 0.1)``) of Fotouhi
case 1 shortened to ``--stop`` seconds, run with :func:`armcosim.sweep.sweep`:

* serial: ``workers=0``, one run after the other in this process;
* pool: ``workers=2``, a ``ProcessPoolExecutor`` with the spawn start method;
* dask: ``dask=2``, a ``LocalCluster(n_workers=2, threads_per_worker=1)``.

Each figure is the wall time of the whole ``sweep()`` call into a fresh output folder,
so the pool's and the cluster's start-up (spawning interpreters, importing numpy, fmpy
and armcosim, extracting the FMUs) is included; the three backends are interleaved,
``--repeats`` times, and the medians are reported with the speed-up over serial. The
per-run rows of the three are checked to be identical.

Two more figures put the speed-up in context: the start-up of each backend (a sweep of two
10 ms runs), and a calibration, the speed-up that ``--workers`` processes of a pure-Python
CPU loop get at the same moment (start-up excluded), which is the ceiling the machine
offers then (on a shared machine, other processes take cores too).

Throughput by FMU set: the same sweep on the 2-process pool with the three pythonfmu
blocks (``fotouhi_case1.toml``), with the C plant (``fotouhi_case1_cplant.toml``) and with
all three blocks native (``fotouhi_case1_native.toml``), interleaved, in runs per second
(start-up included, as a user sees it) and per run (the median wall time of one run inside
a worker).

Run: ``python3 benchmarks/bench_sweep.py [--runs 32] [--stop 12.566] [--repeats 3]
[--throughput-only | --no-throughput]``.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_case1 import CASE1, CASE1_C, CASE1_NATIVE, build_fmus, machine  # noqa: E402

FMU_SETS = {"Python blocks": CASE1, "C plant": CASE1_C, "all native": CASE1_NATIVE}


def _rows(res):
    return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items() if k != "wall_s"}
            for r in res.rows]


def _spin(n: int) -> float:
    """A pure-Python CPU loop (the calibration task)."""
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i * i
    return time.perf_counter() - t0


def calibration(workers: int, tasks: int = 8, n: int = 4_000_000) -> float:
    """Speed-up the machine gives *right now* to ``tasks`` independent CPU loops on a pool of
    ``workers`` processes (start-up excluded): the ceiling for any sweep at that moment,
    since other users of the machine's cores count too."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    t0 = time.perf_counter()
    for _ in range(tasks):
        _spin(n)
    serial = time.perf_counter() - t0
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(_spin, [1000] * workers))                 # start the workers first
        t0 = time.perf_counter()
        list(pool.map(_spin, [n] * tasks))
        parallel = time.perf_counter() - t0
    return serial / parallel


def throughput(args, vary, out: Path) -> dict:
    """Runs per second of the sweep on a pool of ``args.workers`` for each FMU set, interleaved."""
    from armcosim.sweep import sweep
    times = {name: [] for name in FMU_SETS}
    per_run = {name: [] for name in FMU_SETS}
    rows = {}
    for rep in range(args.repeats):
        for name, scen in FMU_SETS.items():
            with contextlib.redirect_stderr(io.StringIO()):
                t0 = time.perf_counter()
                res = sweep(scen, vary, out=out / f"{rep}-{name.replace(' ', '_')}", stop=args.stop,
                            progress=False, workers=args.workers)
                times[name].append(time.perf_counter() - t0)
            assert res.ran == args.runs and res.failed == 0, (name, res.failed, res.rows[:1])
            per_run[name].append(statistics.median(r["wall_s"] for r in res.rows))
            # the run key hashes the scenario (which names other FMU files): compare the figures
            rows.setdefault(name, [{k: v for k, v in r.items() if k != "key"} for r in _rows(res)])
    n_steps = int(round(args.stop / 1e-3))
    print(f"throughput: {args.runs} runs of case 1 to {args.stop:g} s ({n_steps} steps each) on a pool of "
          f"{args.workers}, {args.repeats} repeats (medians), interleaved, start-up included")
    print(f"{'':16s}{'wall s':>9s}{'runs/s':>9s}{'per run s':>11s}{'vs Python':>11s}")
    base = statistics.median(times["Python blocks"])
    figures = {}
    for name in FMU_SETS:
        m = statistics.median(times[name])
        pr = statistics.median(per_run[name])
        print(f"{name:16s}{m:9.2f}{args.runs / m:9.2f}{pr:11.3f}{base / m:10.2f}x")
        figures[name] = {"wall_s": m, "runs_per_s": args.runs / m, "median_run_wall_s": pr, "all_s": times[name]}
    same = all(rows[n] == rows["Python blocks"] for n in FMU_SETS)
    print(f"per-run rows identical across the FMU sets (the twins are bit-identical): {same}")
    figures["rows_identical"] = same
    return figures


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=32)
    ap.add_argument("--stop", type=float, default=12.566, help="stop time of each run (s)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--throughput-only", action="store_true", help="only the throughput by FMU set")
    ap.add_argument("--no-throughput", action="store_true", help="only the backend comparison")
    args = ap.parse_args(argv)
    import importlib.util
    if importlib.util.find_spec("distributed") is None:
        sys.exit("bench_sweep: the dask rows need the 'sweep' extra: pip install 'armcosim[sweep]' "
                 "(or '.[sweep]' in a clone)")
    import logging
    logging.getLogger("armcosim").setLevel(logging.ERROR)
    from armcosim.sweep import sweep

    print(f"machine: {machine()}")
    vary = {"plant.m_b": f"normal(2,0.1)x{args.runs}"}
    with tempfile.TemporaryDirectory(prefix="armcosim-bench-sweep-") as tmp:
        tmp = Path(tmp)
        fmu_dir = tmp / "fmus"
        build_fmus(fmu_dir)
        os.environ["ARMCOSIM_FMU_PATH"] = str(fmu_dir)       # the workers inherit it
        figures = {"machine": machine(), "runs": args.runs, "stop": args.stop, "repeats": args.repeats}
        if not args.no_throughput:
            figures["throughput"] = throughput(args, vary, tmp / "throughput")
        if args.throughput_only:
            print(f"load average after: {' '.join(Path('/proc/loadavg').read_text().split()[:3])}")
            if args.json:
                args.json.write_text(json.dumps(figures, indent=2) + "\n")
            return 0
        # a cluster that is already running, as with --scheduler tcp://HOST:PORT: its start is
        # not part of the sweep (the LocalCluster row includes starting and closing one)
        from dask.distributed import Client, LocalCluster
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True)
        client = Client(cluster)
        backends = {"serial": {"workers": 0}, f"pool ({args.workers})": {"workers": args.workers},
                    f"dask LocalCluster ({args.workers})": {"dask": args.workers},
                    f"dask, running cluster ({args.workers})": {"dask": client}}
        sweep(CASE1, {"plant.m_b": "[2.0]"}, stop=0.01, workers=0, progress=False)      # warm-up, not measured
        times = {b: [] for b in backends}
        rows = {}
        calib, startup = [], {b: [] for b in backends}
        for rep in range(args.repeats):
            calib.append(calibration(args.workers))
            for name, kw in backends.items():        # start-up: a sweep of two 10 ms runs
                t0 = time.perf_counter()
                with contextlib.redirect_stderr(io.StringIO()):
                    sweep(CASE1, {"plant.m_b": "[2.0, 2.1]"}, stop=0.01, progress=False, **kw)
                startup[name].append(time.perf_counter() - t0)
            for name, kw in backends.items():
                out = tmp / f"{rep}-{name.split()[0]}"
                with contextlib.redirect_stderr(io.StringIO()):
                    t0 = time.perf_counter()
                    res = sweep(CASE1, vary, out=out, stop=args.stop, progress=False, **kw)
                    times[name].append(time.perf_counter() - t0)
                assert res.ran == args.runs and res.failed == 0, (name, res.failed, res.rows[:1])
                rows.setdefault(name, _rows(res))
                if rep == 0:
                    per_run = statistics.median(r["wall_s"] for r in res.rows)
                    rows[name + " per-run"] = per_run
        client.close()
        cluster.close()
    base = statistics.median(times["serial"])
    n_steps = int(round(args.stop / 1e-3))
    print(f"sweep: {args.runs} runs of case 1 to {args.stop:g} s ({n_steps} steps each), {args.repeats} repeats "
          f"(medians), interleaved; start-up included")
    print(f"{'':28s}{'wall s':>9s}{'runs/s':>9s}{'speed-up':>10s}{'per run s':>11s}{'start-up s':>12s}")
    for name in backends:
        m = statistics.median(times[name])
        su = statistics.median(startup[name])
        print(f"{name:28s}{m:9.2f}{args.runs / m:9.1f}{base / m:10.2f}{rows[name + ' per-run']:11.3f}{su:12.2f}")
        figures[name] = {"wall_s": m, "speedup": base / m, "all_s": times[name],
                         "median_run_wall_s": rows[name + " per-run"], "startup_s": su}
    cal = statistics.median(calib)
    figures["calibration_speedup"] = cal
    print(f"calibration: {args.workers} processes of a pure-Python CPU loop ran {cal:.2f}x faster than one "
          f"(the machine's parallel ceiling at the time; other sessions share these cores)")
    names = list(backends)
    same = all(rows[n] == rows[names[0]] for n in names[1:])
    print(f"per-run rows identical across the {len(names)} backends: {same}")
    sp = figures[names[1]]["speedup"]
    print(f"target: >= 1.8x on {args.workers} workers: pool {sp:.2f}x "
          f"({'met' if sp >= 1.8 else 'NOT met'}), dask LocalCluster {figures[names[2]]['speedup']:.2f}x, "
          f"dask on a running cluster {figures[names[3]]['speedup']:.2f}x")
    print(f"load average after: {' '.join(Path('/proc/loadavg').read_text().split()[:3])}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
