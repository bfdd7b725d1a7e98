"""The master's compiled stepping loop against its Python loop, side by side, on native FMUs.

Fotouhi case 1 with all three blocks native (``scenarios/fotouhi_case1_native.toml``),
12 566 steps of 1 ms, through :class:`~armcosim.master.Execution` twice per repeat: with the
compiled loop (``armcosim.master.fastloop``, the default for native FMI 2.0 co-simulation
FMUs) and with the Python loop (``ARMCOSIM_FASTLOOP=0``).  Both make the same FMI calls on
the same instances; the recorded rows are checked to be bit-identical.

Timed is the stepping loop only: ``Execution.run`` minus the same run stopped after one step
(initialisation), medians of ``--repeats``, interleaved.  "per component-step" divides by
the three FMUs.  The FMUs' own time inside their calls is in both (the run metadata's
``component_time_s``, measured around each call by both loops), so the difference is the
loop's own cost.

Run: ``python3 benchmarks/bench_compiled_loop.py [--repeats 5] [--fmu-dir DIR]``.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_case1 import CASE1_NATIVE, build_fmus, machine  # noqa: E402


def once(system, fast: bool):
    from armcosim.master import Execution
    os.environ["ARMCOSIM_FASTLOOP"] = "1" if fast else "0"
    with Execution(system, progress=False) as ex:
        result = ex.run()
    md = result.metadata
    assert md["stepping_loop"] == ("compiled" if fast else "python"), md["stepping_loop"]
    return md["wall_time_s"], md["component_time_s"], result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fmu-dir", type=Path, default=None)
    args = ap.parse_args(argv)
    import logging
    logging.getLogger("armcosim").setLevel(logging.ERROR)
    from armcosim.master import check_scenario

    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="armcosim-bench-loop-") as tmp:
        fmu_dir = args.fmu_dir
        if fmu_dir is None:
            fmu_dir = Path(tmp) / "fmus"
            with contextlib.redirect_stderr(io.StringIO()):
                build_fmus(fmu_dir)
        system = check_scenario(CASE1_NATIVE, fmu_path=[fmu_dir])
        empty = check_scenario(CASE1_NATIVE, fmu_path=[fmu_dir], stop=system.experiment.start + system.experiment.step)
        once(system, True)                              # warm-up (and the first build of the loop)
        once(system, False)
        t = {True: [], False: []}
        t0 = {True: [], False: []}
        inside = {True: [], False: []}
        results = {}
        for _ in range(args.repeats):
            for fast in (True, False):
                w, comp, results[fast] = once(system, fast)
                t[fast].append(w)
                inside[fast].append(comp)
                t0[fast].append(once(empty, fast)[0])
    N = system.experiment.n_steps
    a, b = results[True].data, results[False].data
    same = a.dtype.names == b.dtype.names and all(np.array_equal(a[c], b[c]) for c in a.dtype.names)
    n_comp = len(system.components)
    print(f"case 1, all native, {N} steps of 1 ms, {n_comp} FMUs, 10 FMI calls per step; medians of {args.repeats}:")
    loop = {}
    for fast, label in ((False, "our master, Python loop"), (True, "our master, compiled loop")):
        m = statistics.median(t[fast]) - statistics.median(t0[fast])
        loop[fast] = m
        c = statistics.median(inside[fast])
        print(f"  {label:28s} {m:7.3f} s  {1e6 * m / N:6.2f} µs/step  {1e6 * m / N / n_comp:5.2f} µs per "
              f"component-step  (inside the FMUs' calls {1e6 * c / N:5.2f} µs/step)")
    print(f"  Python loop / compiled loop {loop[False] / loop[True]:6.2f}")
    print(f"  recorded rows bit-identical ({len(a.dtype.names)} columns x {len(a)} rows): {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
