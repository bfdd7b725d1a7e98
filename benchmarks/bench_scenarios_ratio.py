"""Every paper scenario with the pythonfmu FMUs against its monolithic reference, side by side.

For Fotouhi cases 1-5 (``scenarios/fotouhi_case*.toml`` with the three pythonfmu blocks) the
reference is the efficient monolithic solve of :mod:`armcosim.papers.fotouhi1999.reference_fast`
read from the same scenario file (DOP853, rtol 1e-10, atol 1e-12, resets as events, outputs
over the grid with numpy); for the Ge scenarios it is the one-ODE solve of the same closed loop,
tabulated on the 1 ms grid: :func:`armcosim.papers.ge2000.reference.reference_ge` (DOP853,
rtol 1e-10) and :func:`armcosim.papers.ge2000.reference_rbf.reference_ge_rbf` (DOP853, rtol 1e-8,
1805 states). The co-simulation is ``Execution.run`` of the scenario through our master (its
compiled stepping loop, the default), with the FMUs built from the current sources and, with
``--before DIR``, also with FMUs built by another version (main's, say), in the same process.

Each figure is the median of ``--repeats`` runs, interleaved (reference, this build, before);
the ratio is to the reference measured in the same run. The machine is noisy: read the ratios.

Run: ``python3 benchmarks/bench_scenarios_ratio.py [--repeats 3] [--before DIR] [--only NAME ...]``.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from benchlib import fmus_to_measure, load_average

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
FOTOUHI = ("fotouhi_case1", "fotouhi_case2", "fotouhi_case3", "fotouhi_case4a", "fotouhi_case4b", "fotouhi_case5")
GE = ("ge_model_based", "ge_rbf")


def cosim(name: str, fmu_dir: Path) -> float:
    from armcosim.master import Execution, check_scenario

    system = check_scenario(SCENARIOS / f"{name}.toml", fmu_path=[fmu_dir])
    with Execution(system, progress=False) as ex:
        t0 = time.perf_counter()
        ex.run()
        return time.perf_counter() - t0


def reference(name: str, fmu_dir: Path) -> float:
    if name in FOTOUHI:
        from armcosim.papers.fotouhi1999 import reference_fast

        setup = reference_fast.load_setup(SCENARIOS / f"{name}.toml", fmu_path=fmu_dir)
        t0 = time.perf_counter()
        reference_fast.simulate(setup)
        return time.perf_counter() - t0
    from armcosim.papers.ge2000 import reference as ge, reference_rbf

    t0 = time.perf_counter()
    if name == "ge_model_based":
        ge.reference_ge(t_end=12.566, dt_output=1e-3)
    else:
        reference_rbf.reference_ge_rbf(t_end=12.566, dt_output=1e-3)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--before", type=Path, default=None, help="FMUs built by another version, as a column")
    ap.add_argument("--fmu-dir", type=Path, default=None, help="use these prebuilt FMUs instead of building")
    ap.add_argument("--only", nargs="*", default=None, help="scenario names (default: all eight)")
    args = ap.parse_args(argv)
    names = args.only or list(FOTOUHI + GE)
    with tempfile.TemporaryDirectory(prefix="armcosim-bench-ratio-") as tmp:
        fmu_dir = fmus_to_measure(args.fmu_dir, tmp)
        print(f"load average {load_average()}; medians of "
              f"{args.repeats}, interleaved; run s (ratio to the reference)")
        head = f"{'scenario':18s}{'reference':>11s}{'this build':>18s}"
        print(head + (f"{'before':>18s}" if args.before else ""))
        for name in names:
            cosim(name, fmu_dir)                     # first run: imports, extraction caches
            ref, ours, before = [], [], []
            for _ in range(args.repeats):
                ref.append(reference(name, fmu_dir))
                ours.append(cosim(name, fmu_dir))
                if args.before:
                    before.append(cosim(name, args.before))
            r, o = statistics.median(ref), statistics.median(ours)
            line = f"{name:18s}{r:11.3f}{o:11.3f} ({o / r:4.2f})"
            if args.before:
                b = statistics.median(before)
                line += f"{b:11.3f} ({b / r:4.2f})"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
