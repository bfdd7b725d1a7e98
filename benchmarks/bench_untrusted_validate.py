"""``armcosim validate`` on each crafted file of issue 26: wall time and peak memory.

Each file is made by ``tests/master/crafted.py`` (the same makers the tests use) from the C
test FMUs, built here into a temporary folder. Each command runs ``--repeats`` times in a
fresh interpreter (``sys.executable -m armcosim.cli ...``), started by a small probe
process that reports the child's wall time and ``ru_maxrss``; the table gives medians, and
as the baseline ``validate`` of a plain valid scenario of the same FMUs (the interpreter's
own start-up: importing numpy, fmpy and armcosim). The contract (docs/security.md): every
crafted file under 2 s and 200 MB.

    python3 benchmarks/bench_untrusted_validate.py [--repeats 3]
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests" / "master"), str(ROOT / "tools")]

import crafted  # noqa: E402
from testfmus import build_c_fmu  # noqa: E402

PROBE = ("import resource, subprocess, sys, time\n"
         "t = time.perf_counter()\n"
         "p = subprocess.run(sys.argv[1:], capture_output=True, text=True, timeout=600)\n"
         "w = time.perf_counter() - t\n"
         "print(p.returncode, w, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n")


def measure(cmd: list[str], cwd: Path) -> tuple[int, float, float]:
    out = subprocess.run([sys.executable, "-c", PROBE, sys.executable, "-m", "armcosim.cli", *cmd],
                         capture_output=True, text=True, cwd=cwd, timeout=700).stdout.split()
    return int(out[0]), float(out[1]), int(out[2]) / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="armcosim-bench-untrusted-"))
    try:
        fmus = work / "fmus"
        fmus.mkdir()
        for kind in ("gain", "source"):
            build_c_fmu(kind, fmus)
        base = work / "base"
        base.mkdir()
        for n in ("CSource.fmu", "CGain.fmu"):
            shutil.copyfile(fmus / n, base / n)
        (base / "s.toml").write_text(crafted.SCENARIO)
        cases = {"baseline: a valid scenario": (lambda d, f: base / "s.toml", ["validate"], None)}
        cases.update(crafted.VALIDATED)
        print(f"{'crafted file':44s} {'size on disk':>13s} {'exit':>4s} {'wall s':>7s} {'peak MB':>8s}")
        for name, (make, cmd, _) in cases.items():
            d = work / f"case{len(name)}-{abs(hash(name)) % 10000}"
            d.mkdir()
            target = make(d, fmus)
            disk = sum(p.stat().st_blocks * 512 for p in Path(target).parent.iterdir() if p.is_file())
            runs = [measure([*cmd, str(target)], d) for _ in range(args.repeats)]
            codes = {r[0] for r in runs}
            print(f"{name:44s} {disk / 1024:>10.0f} kB {'/'.join(map(str, sorted(codes))):>4s} "
                  f"{statistics.median(r[1] for r in runs):>7.2f} {statistics.median(r[2] for r in runs):>8.0f}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
