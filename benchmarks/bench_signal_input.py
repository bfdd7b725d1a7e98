"""A recorded input signal with a value every step (SlidingCrank-style, issue 27), side by side with fmpy.

One FMU driven by a CSV of 100 000 rows (one per communication step of 1e-4 s over 10 s, ``time,u``
with ``u = sin(2 pi t)``), every output recorded at every step:

- CS: the C test FMU ``CGain`` (``y = k u``): ``armcosim run CGain.fmu --input u.csv`` against
  ``fmpy.simulate_fmu(..., input=read_csv("u.csv"), output_interval=1e-4)``, each in a fresh process,
  wall time of the whole call (CSV read, run, results) measured inside the process.
- ME: ``TwoLinkArmC`` through its model-exchange interface (``tau[1]``, ``tau[2]`` from the table),
  integrated with CVode, 20 000 rows (2 s) by default: our master (inputs held over each step, the
  solver restarted where they change: at every step here) against ``fmpy.simulate_fmu(fmi_type=
  "ModelExchange", solver="CVode")`` (inputs interpolated inside the solver), one run each.

Runs alternate; figures are medians of ``--repeats``.
Run: ``python3 benchmarks/bench_signal_input.py [--repeats 3] [--rows 100000]``.
"""
from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

FMPY = """
import sys, time
from fmpy import simulate_fmu
from fmpy.util import read_csv
fmu, csv, stop, h = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
t0 = time.perf_counter()
me = len(sys.argv) > 5
kw = dict(fmi_type="ModelExchange", solver="CVode", output=["phi[2]"]) if me else dict(step_size=h, output=["y"])
r = simulate_fmu(fmu, input=read_csv(csv), stop_time=stop, output_interval=h, **kw)
print(time.perf_counter() - t0, len(r), float(r[r.dtype.names[-1]][-1]))
"""

OURS = """
import sys, time
from pathlib import Path
from armcosim import cli
argv = sys.argv[1:]
t0 = time.perf_counter()
rc = cli.main(argv)
wall = time.perf_counter() - t0
from armcosim.results import load
r = load(Path(argv[argv.index("--out") + 1]))
print(wall, len(r.data), float(r.data[r.columns[-1]][-1]), rc)
"""


def _run(code: str, *args: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                          timeout=1800)
    if done.returncode:
        raise SystemExit(done.stderr[-2000:])
    return done.stdout.strip().splitlines()[-1].split()     # the last line (an FMU may log above it)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rows", type=int, default=100_000)
    ap.add_argument("--me-rows", type=int, default=20_000)
    args = ap.parse_args()
    from testfmus import build_c_fmu
    h = 1e-4
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        build_c_fmu("gain", d)
        n = args.rows
        stop = n * h
        t = np.arange(n + 1) * h
        u = np.sin(2 * np.pi * t)
        (d / "u.csv").write_text("time,u\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), u.tolist())))
        fmpy_s, ours_s = [], []
        for i in range(args.repeats):
            f = _run(FMPY, d / "CGain.fmu", d / "u.csv", stop, h)
            o = _run(OURS, "run", str(d / "CGain.fmu"), "--input", str(d / "u.csv"), "--outputs", "y", "--stop",
                     str(stop), "--step", str(h), "--out", str(d / f"r{i}"), "--quiet", "--no-progress")
            fmpy_s.append(float(f[0]))
            ours_s.append(float(o[0]))
            assert int(f[1]) == int(o[1]) == n + 1, (f, o)
        fm, om = statistics.median(fmpy_s), statistics.median(ours_s)
        print(f"CS, CGain, {n} rows, one per step of {h:g} s, every step recorded ({args.repeats} alternated runs):")
        print(f"  fmpy simulate_fmu(input=...)      {fm:7.2f} s   (runs: {', '.join(f'{x:.2f}' for x in fmpy_s)})")
        print(f"  armcosim run CGain.fmu --input    {om:7.2f} s   (runs: {', '.join(f'{x:.2f}' for x in ours_s)})")
        print(f"  ratio armcosim / fmpy             {om / fm:7.2f}")

        # ME: the C plant's model-exchange interface, torques from the table
        plant = ROOT / "build" / "fmus" / "TwoLinkArmC.fmu"
        if not plant.is_file():
            print("ME: build/fmus/TwoLinkArmC.fmu missing (python3 build_fmus.py); skipped")
            return
        m = args.me_rows
        tm = np.arange(m + 1) * h
        (d / "tau.csv").write_text("time,tau[1],tau[2]\n" + "".join(
            f"{a!r},{2 * math.sin(3 * a)!r},{math.cos(2 * a)!r}\n" for a in tm.tolist()))
        (d / "me.toml").write_text(f"""
[experiment]
stop = {m * h!r}
step = {h!r}
[components.plant]
fmu = "{plant}"
interface = "model-exchange"
inputs = {{ file = "tau.csv" }}
[output]
variables = ["plant.phi"]
""")
        o = _run(OURS, "run", str(d / "me.toml"), "--out", str(d / "me"), "--quiet", "--no-progress")
        f = _run(FMPY, plant, d / "tau.csv", m * h, h, "me")
        print(f"ME, TwoLinkArmC (CVode), {m} rows, one per step of {h:g} s, one run each:")
        print(f"  fmpy simulate_fmu(ModelExchange)  {float(f[0]):7.2f} s   ({f[1]} rows, phi[2] at the end "
              f"{float(f[2]):.6g} rad)")
        print(f"  armcosim run (interface = ME)     {float(o[0]):7.2f} s   ({o[1]} rows, phi[2] at the end "
              f"{float(o[2]):.6g} rad)")


if __name__ == "__main__":
    main()
