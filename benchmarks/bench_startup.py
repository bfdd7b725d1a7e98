"""Start-up of the command line against ``python3 -c "import numpy"``, side by side.

Each command is a fresh interpreter, run interleaved with the others ``--repeats`` times;
the figures are medians of wall time and every ratio is to ``import numpy`` measured in the
same run (the machine is shared: only ratios mean something). The target (issue 16) is
``armcosim --help`` within 3x of ``import numpy``.

Commands: ``python3 -c pass`` (the interpreter alone), ``import numpy``, ``armcosim --help``,
``armcosim run --help``, ``armcosim validate SCENARIO`` (reads the FMUs' modelDescriptions;
needs the FMUs: ``--fmu-dir`` or ``$ARMCOSIM_FMU_PATH``; left out when they are not found).

Run: ``python3 benchmarks/bench_startup.py [--repeats 9] [--fmu-dir DIR]``.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _time(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=ROOT)
    dt = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}): {done.stderr.decode()[-500:]}")
    return dt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--fmu-dir", default=None, help="folder with the built FMUs (for the validate row)")
    args = ap.parse_args(argv)
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    if args.fmu_dir:
        env["ARMCOSIM_FMU_PATH"] = args.fmu_dir
    py = sys.executable
    cli = [py, "-m", "armcosim.cli"]
    rows = {
        "python3 -c pass": [py, "-c", "pass"],
        "import numpy": [py, "-c", "import numpy"],
        "armcosim --help": cli + ["--help"],
        "armcosim run --help": cli + ["run", "--help"],
    }
    validate = cli + ["validate", str(ROOT / "scenarios" / "fotouhi_case1.toml")]
    if subprocess.run(validate, capture_output=True, env=env, cwd=ROOT).returncode == 0:
        rows["armcosim validate case1"] = validate
    else:
        print("(validate left out: the FMUs were not found; pass --fmu-dir)")
    times: dict[str, list[float]] = {k: [] for k in rows}
    for _ in range(args.repeats):
        for name, cmd in rows.items():
            times[name].append(_time(cmd, env))
    base = statistics.median(times["import numpy"])
    print(f"{'command':<26} {'median s':>9} {'x import numpy':>15}")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"{name:<26} {m:9.3f} {m / base:15.2f}")
    ratio = statistics.median(times["armcosim --help"]) / base
    print(f"armcosim --help / import numpy = {ratio:.2f} (target <= 3)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
