"""``armcosim sweep SCENARIO --vary NAME=SPEC ... --out DIR``: run a scenario over a design."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..sweep import SweepSpecError, parse_vary, sweep
from ..sweep.design import GRID_FORMS
from .options import add_override_arguments, overrides

__all__ = ["add_parser", "run"]

def _metrics_help() -> str:
    """The sweep.csv columns: the base ones, each paper's metrics, the fallback."""
    from ..papers import papers
    parts = ["Columns of sweep.csv: run, key, status (ok/failed), message, wall_s (s), t_end (s, the last\n"
             "recorded time), the varied variables, then the metrics of each run."]
    parts += [p.sweep_metrics_help for p in papers() if p.sweep_metrics_help]
    parts.append("Any other system: final:<column> of the scenario's [metadata].summary variables.\n"
                 "Your own metrics (from Python): armcosim.api.sweep(..., metrics={\"name\": f}) with\n"
                 "f(result) -> float adds a column per metric (docs/api.md, \"Sweeps\").\n"
                 "See docs/performance.md.")
    return "\n".join(parts)



def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``sweep`` on the ``armcosim`` subparsers."""
    p = subparsers.add_parser(
        "sweep", help="run a scenario over a grid / random design, on a process pool or dask",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run SCENARIO once per design point; one row per run in DIR/sweep.csv.\n\n"
                    "Design: every --vary NAME=SPEC is one axis: a grid, [v1,v2,...] (a vector's base name\n"
                    "takes whole vectors: [[25,25],[100,100]]) or one value, or a random draw\n"
                    "(normal(mu,sigma)xN, uniform(a,b)xN; seeded by --seed and the name). Grids:\n"
                    + "".join(f"  {f}\n" for f in GRID_FORMS) +
                    "Tied variables: --vary NAME1,NAME2=SPEC sets them all to each value of the axis\n"
                    "(or, a list of one value per variable, one each): controller.kp[1],controller.kp[2]=25:100:n=4.\n"
                    "Runs = full factorial of the grids (first --vary slowest) x the N random samples:\n"
                    "all random variables need the same N, draw i of each forms sample i, and every grid\n"
                    "point uses the same N samples. E.g. --vary controller.gamma0[2]=150:200:step=10\n"
                    "--vary plant.m_b=normal(2,0.1)x64 gives 6 x 64 = 384 runs. Without --vary: the\n"
                    "scenario's [sweep] table (docs/scenario-format.md).\n\n"
                    "Resume: a run whose key (hash of the scenario file, the varied values and the fixed\n"
                    "overrides) is in DIR/sweep.csv is skipped. A failing run is recorded with its message;\n"
                    "the others go on. Exit code 0 if every run in the table is ok, 1 if any failed,\n"
                    "2 for an invalid specification (every design point is checked against the FMUs first,\n"
                    "also with --dry-run).",
        epilog=_metrics_help())
    p.add_argument("scenario", help="scenario .toml (or .ssp) file")
    p.add_argument("--vary", action="append", default=None, metavar="NAME=SPEC",
                   help="axis to vary (repeatable; NAME1,NAME2=SPEC ties variables): a:b:n=N | a:b:step=S | "
                        "[v1,v2,...] | normal(mu,sigma)xN | uniform(a,b)xN (default: the scenario's [sweep])")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the random draws (default: the scenario's [sweep].seed, else 0)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="process-pool size (default: number of CPUs; 0: in this process, serially)")
    g.add_argument("--dask-local", type=int, default=None, metavar="N",
                   help="run on a dask LocalCluster of N single-threaded worker processes")
    g.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="run on an existing dask cluster (tcp://HOST:PORT); workers need armcosim, "
                        "--nthreads 1 and the scenario/FMU paths")
    p.add_argument("--out", required=True, metavar="DIR", help="folder of sweep.csv (resumable)")
    p.add_argument("--per-run-csv", action="store_true", help="also write DIR/runs/<run>-<key>/results.csv")
    p.add_argument("--retry-failed", action="store_true", help="rerun the runs sweep.csv records as failed")
    p.add_argument("--overwrite", action="store_true",
                   help="start a new table in DIR (default: keep its rows; runs already there are skipped)")
    p.add_argument("--merge", action="store_true",
                   help="add these runs to a folder holding a different design or scenario text (refused "
                        "otherwise); its rows then carry design and scenario_sha256")
    p.add_argument("--dry-run", action="store_true", help="print the design and exit")
    p.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    add_override_arguments(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """``armcosim sweep``: returns 0 (all ok), 1 (some run failed), 2 (invalid specification)."""
    vary: dict[str, str] | None = {} if args.vary else None
    problems = []
    for text in args.vary or ():
        try:
            name, spec = parse_vary(text)
        except SweepSpecError as e:
            problems += e.problems
            continue
        if name in vary:
            problems.append(f"--vary {name}: given twice")
        vary[name] = spec
    if problems:
        raise SweepSpecError(problems)
    kw = overrides(args)
    if args.dry_run:
        from ..sweep.runner import plan
        points, _ = plan(args.scenario, vary, seed=args.seed, **kw)    # every point checked, as a sweep does
        print(f"{len(points)} runs; first {min(len(points), 5)}:")
        for p in points[:5]:
            print("  " + ", ".join(f"{k} = {v!r}" for k, v in p.items()))
        return 0
    dask = args.dask_local if args.dask_local is not None else args.scheduler
    res = sweep(args.scenario, vary, out=args.out, seed=args.seed, workers=args.workers, dask=dask,
                per_run_csv=args.per_run_csv, retry_failed=args.retry_failed, overwrite=args.overwrite,
                merge=args.merge, progress=False if args.no_progress else None, **kw)
    for note in res.notes:
        print(f"armcosim sweep: note: {note}", file=sys.stderr)
    ok = len(res) - res.failed
    print(f"{Path(args.scenario).stem}: {res.design_size} runs in the design, {res.ran} run now, "
          f"{res.skipped} already in {res.path}; {ok} ok, {res.failed} failed; {res.wall_s:.3g} s")
    if res.failed:
        for r in res.rows:
            if r.get("status") != "ok":
                print(f"  run {r['run']} ({r['key']}): {r['message'][:300]}", file=sys.stderr)
                break
        return 1
    return 0
