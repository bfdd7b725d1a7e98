"""Case 1 in our master against Ecos (ecospy, in-process) on the same FMUs, side by side.

Both run Fotouhi case 1 with the wiring that Ecos can execute (``scenarios/fotouhi_case1_lag.toml``:
the controller reads ``plant.ddphi_lag``, no direct feedthrough resolved at communication
points), h = 1 ms, 12 566 steps, the same three FMUs (Python plant, or the C plant with
``--c-plant``). Our master runs ``algorithm = "jacobi-sampled"`` (Ecos' semantics; the
results agree to 1e-11, ``tests/hosts``) and, for reference, ``"jacobi"``, each twice: as it
always runs (every output recorded at every step) and "lean" (``[output]`` restricted to the
one value read from Ecos, recorded at the end), which is the like-for-like comparison. Ecos is stepped with one ``step(N)`` call and only
the final estimates are read (its cheapest use). Runs are interleaved; figures are medians of
``--repeats``; the time is the stepping loop only (instantiation and initialisation excluded
on both sides: ``Execution.run`` minus its initialisation, and Ecos' ``step``).

Run: ``python3 benchmarks/bench_ecos.py [--repeats 3] [--c-plant]``.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))


def master_run(system_loader, algorithm):
    from armcosim.master import Execution
    system = system_loader(algorithm)
    ex = Execution(system, progress=False)
    with ex:
        t0 = time.perf_counter()
        result = ex.run()
        wall = time.perf_counter() - t0
    return wall, result.data["controller.p_hat[1]"][-1]


def ecos_run(system):
    from hostlib import ecos_stepping_time
    wall, values = ecos_stepping_time(system, ["controller.p_hat[1]"])
    return wall, values["controller.p_hat[1]"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--c-plant", action="store_true", help="use TwoLinkArmC for the plant")
    ap.add_argument("--stop", type=float, default=None)
    args = ap.parse_args()
    from armcosim.master.fmi.hostenv import HostEnvError, import_ecospy
    try:
        import_ecospy()
    except HostEnvError as exc:
        sys.exit(f"bench_ecos: {exc}")
    from armcosim.master import check_scenario
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", tmp, "--quiet"], check=True)
        text = (ROOT / "scenarios" / "fotouhi_case1_lag.toml").read_text()
        if args.c_plant:
            text = text.replace('fmu = "TwoLinkArm.fmu"', 'fmu = "TwoLinkArmC.fmu"')
        scen = Path(tmp) / "case1_lag.toml"
        scen.write_text(text)
        # like for like: record only what Ecos is asked for (its final m_a^), at the end
        lean = Path(tmp) / "case1_lag_lean.toml"
        lean.write_text(text.replace("[metadata]", '[output]\nvariables = ["controller.p_hat[1]"]\n'
                                     "output_interval = STOP\n\n[metadata]"))

        stop = args.stop if args.stop is not None else check_scenario(scen, fmu_path=[tmp]).experiment.stop
        lean.write_text(lean.read_text().replace("STOP", repr(stop)))

        def load(algorithm, path=scen):
            return check_scenario(path, fmu_path=[tmp], algorithm=algorithm, stop=args.stop)

        times = {"ours, jacobi-sampled": [], "ours, jacobi": [],
                 "ours, jacobi-sampled, lean": [], "ours, jacobi, lean": [], "Ecos (ecospy)": []}
        finals = {}
        for _ in range(args.repeats):
            for algo in ("jacobi-sampled", "jacobi"):
                for label, path in (("", scen), (", lean", lean)):
                    w, v = master_run(lambda a: load(a, path), algo)
                    times[f"ours, {algo}{label}"].append(w)
                    finals[f"ours, {algo}{label}"] = v
            w, v = ecos_run(load("jacobi-sampled"))
            times["Ecos (ecospy)"].append(w)
            finals["Ecos (ecospy)"] = v
        n = load("jacobi").experiment.n_steps
        ecos = statistics.median(times["Ecos (ecospy)"])
        plant = "C plant" if args.c_plant else "Python plant"
        print(f"case 1 (lag wiring, {plant}), {n} steps of 1 ms, median of {args.repeats}:")
        print("  (ours: every output recorded at every step; 'lean': only the final m_a^, as read from Ecos)")
        for name, ts in times.items():
            med = statistics.median(ts)
            print(f"  {name:28s} {med:7.3f} s  {med / n * 1e6:7.1f} µs/step  ratio to Ecos {med / ecos:5.2f}"
                  f"  final m_a^ = {finals[name]:.12f}")


if __name__ == "__main__":
    main()
