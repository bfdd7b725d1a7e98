"""Our pythonfmu FMUs in non-Python hosts, before and after the loader (issue 13), side by side.

Part 1, per-FMI-call cost: a small C host (``tools/hostlib/fmi2_host.c``, compiled
here) steps one FMU 2000 times (one ``fmi2DoStep`` + one ``fmi2GetReal`` per step, 5
instantiations, median) in three set-ups:

- *before*: pythonfmu's own library as the binary, in the environment ``armcosim host-env``
  prints (libpython preloaded): every call creates and destroys a Python thread state;
- *after*: the FMU's binary as built (our loader), under an empty environment: one thread
  state per host thread;
- *Python host*: fmpy's ``FMU2Slave`` in a Python process, the same calls through ctypes.

Part 2, case 1 (lag wiring) from the command line, whole-process wall time: ``armcosim run``
against the ``ecos`` binary on the exported SSP (the README's command: default threading, and
``--noParallel``), the FMUs with the loader (no environment) and, for *before*, the same SSP
with pythonfmu's library swapped back in (run with host-env).

Runs are interleaved; figures are medians of ``--repeats``.
Run: ``python3 benchmarks/bench_fmu_hosts.py [--repeats 3] [--skip-ecos]``.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
STEPS = 2000

FMPY_LOOP = """
import sys, time, statistics
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
path, vr, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
md = read_model_description(path); d = extract(path)
per = []
for k in range(5):
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, instanceName="b", modelIdentifier=md.coSimulation.modelIdentifier)
    f.instantiate(); f.setupExperiment(startTime=0.0); f.enterInitializationMode(); f.exitInitializationMode()
    t0 = time.perf_counter()
    for i in range(steps):
        f.doStep(i * 1e-3, 1e-3); f.getReal([vr])
    per.append((time.perf_counter() - t0) / steps * 1e6)
    f.terminate(); f.freeInstance()
print(statistics.median(per))
"""


def compile_host(work: Path) -> Path:
    from hostlib import build_c_host
    return build_c_host(work, warnings_as_errors=False)


CRASHES: dict[str, int] = {}


def per_step_c(host, unzip, library, guid, vr, env, label) -> float:
    done = subprocess.run([str(host), str(library), str(unzip), guid, "5", str(STEPS), str(vr)],
                          env=env, capture_output=True, text=True)
    if done.returncode != 0:        # counted: the old set-up sometimes aborts at exit
        CRASHES[label] = CRASHES.get(label, 0) + 1
    return float(next(line.split()[1] for line in done.stdout.splitlines() if line.startswith("per_step_us")))


def with_pythonfmu_binary(fmu: Path, dest: Path) -> Path:
    """A copy of ``fmu`` whose linux64 binary is pythonfmu's library again (the old FMUs)."""
    with zipfile.ZipFile(fmu) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    model = next(n for n in entries if n.startswith("binaries/linux64/") and not n.endswith("libpythonfmu-export.so"))
    entries[model] = entries.pop("binaries/linux64/libpythonfmu-export.so")
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for n in sorted(entries):
            z.writestr(n, entries[n])
    return dest


def timed(cmd, env, cwd) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{cmd[0]} failed ({done.returncode}): {done.stdout[-1000:]} {done.stderr[-1000:]}")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-ecos", action="store_true")
    args = ap.parse_args()
    from fmpy import read_model_description

    from armcosim.master.fmi.hostenv import environ_for_host, host_environment
    from armcosim.master.ssp_export import export_ssp
    host_env = {k: v for k, v in host_environment().items()}
    with tempfile.TemporaryDirectory(prefix="bench_hosts_") as tmp:
        tmp = Path(tmp)
        fmus = tmp / "fmus"
        subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", str(fmus), "--quiet"], check=True)
        host = compile_host(tmp)
        cases = {"EllipseTrajectory": "phi_d[1]", "TwoLinkArm": "phi[1]"}
        rows = {}
        for name, var in cases.items():
            fmu = fmus / f"{name}.fmu"
            md = read_model_description(str(fmu))
            vr = next(v.valueReference for v in md.modelVariables if v.name == var)
            unzip = tmp / name
            with zipfile.ZipFile(fmu) as z:
                z.extractall(unzip)
            lib_dir = unzip / "binaries" / "linux64"
            times = {"C host, before (pythonfmu library, host-env)": [], "C host, after (loader, env -i)": [],
                     "Python host (fmpy)": []}
            for _ in range(args.repeats):
                times["C host, before (pythonfmu library, host-env)"].append(
                    per_step_c(host, unzip, lib_dir / "libpythonfmu-export.so", md.guid, vr, host_env, "before"))
                times["C host, after (loader, env -i)"].append(
                    per_step_c(host, unzip, lib_dir / f"{name}.so", md.guid, vr, {}, "after"))
                out = subprocess.run([sys.executable, "-c", FMPY_LOOP, str(fmu), str(vr), str(STEPS)],
                                     capture_output=True, text=True, check=True).stdout
                times["Python host (fmpy)"].append(float(out.strip()))
            rows[name] = {k: statistics.median(v) for k, v in times.items()}
        print(f"per step (one fmi2DoStep + one fmi2GetReal), µs, median of {args.repeats} runs x 5 instances x {STEPS} steps:")
        for name, r in rows.items():
            before, after, py = r.values()
            print(f"  {name}:")
            for label, v in r.items():
                print(f"    {label:46s} {v:8.2f}")
            print(f"    before/after {before / after:5.2f}x; after/Python host {after / py:5.2f}x")
        print(f"  C host runs that exited non-zero (after printing their figures): {CRASHES or 'none'}")
        if args.skip_ecos:
            return

        import hostlib
        scenario = ROOT / "scenarios" / "fotouhi_case1_lag.toml"
        ssp = export_ssp(scenario, tmp / "case1_lag.ssp", fmu_path=[fmus])
        old = tmp / "old_fmus"
        old.mkdir()
        for f in fmus.glob("*.fmu"):
            with zipfile.ZipFile(f) as z:
                has_loader = "binaries/linux64/libpythonfmu-export.so" in z.namelist()
            if has_loader:
                with_pythonfmu_binary(f, old / f.name)
            else:
                (old / f.name).write_bytes(f.read_bytes())
        old_ssp = export_ssp(scenario, tmp / "case1_lag_old.ssp", fmu_path=[old])
        exp = hostlib.system_of(scenario, fmus).experiment
        ecos = hostlib.ecos_executable(tmp)
        bare = hostlib.with_tbb({"PATH": "/usr/bin:/bin"})
        env_old = hostlib.with_tbb(environ_for_host())
        me = dict(os.environ)
        me["ARMCOSIM_FMU_PATH"] = str(fmus)
        sim = [str(ecos), "simulate", "--parameterSet", "initialValues", "--stepSize", repr(exp.step),
               "--stopTime", repr(exp.stop), "-l", "warn"]
        runs = {
            "armcosim run (jacobi-sampled)": ([sys.executable, "-c", "import sys; from armcosim.cli import main; "
                                               "sys.exit(main(sys.argv[1:]))", "run", str(scenario),
                                               "--algorithm", "jacobi-sampled", "--fmu-path", str(fmus),
                                               "--quiet", "--overwrite", "--out", str(tmp / "run")], me),
            "ecos, after (loader, bare env)": ([*sim, "--path", str(ssp)], bare),
            "ecos --noParallel, after": ([*sim, "--path", str(ssp), "--noParallel"], bare),
            "ecos, before (host-env)": ([*sim, "--path", str(old_ssp)], env_old),
        }
        times = {k: [] for k in runs}
        for _ in range(args.repeats):
            for label, (cmd, env) in runs.items():
                work = tmp / ("work_" + "".join(ch if ch.isalnum() else "_" for ch in label))
                work.mkdir(exist_ok=True)
                times[label].append(timed(cmd, env, work))
        ours = statistics.median(times["armcosim run (jacobi-sampled)"])
        print(f"case 1, lag wiring, {exp.n_steps} steps of {exp.step} s, whole-process wall time, median of {args.repeats}:")
        for label, ts in times.items():
            med = statistics.median(ts)
            print(f"  {label:34s} {med:7.2f} s   ratio to armcosim run {med / ours:5.2f}   "
                  f"(runs: {', '.join(f'{t:.2f}' for t in ts)})")


if __name__ == "__main__":
    main()
