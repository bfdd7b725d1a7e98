"""``armcosim run SCENARIO``: run, write results.csv + run.json, print a short summary."""
from __future__ import annotations

import sys
from pathlib import Path

from .options import add_override_arguments, overrides


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("run", help="run a scenario (or rerun a run from its run.json)",
                              description="Run a scenario and write DIR/results.csv and DIR/run.json "
                                          "(default DIR: runs/<scenario name>), streamed while the run steps. Exit code 0, "
                                          "1 (the run failed; partial results are kept), 2 (invalid scenario or "
                                          "output folder), 130/143 (stopped by SIGINT/SIGTERM at a communication "
                                          "point; partial results kept).")
    p.add_argument("scenario", help="scenario .toml (or .ssp) file, or a run's run.json (or its folder) to rerun "
                                    "that run: its recorded scenario text, overrides and FMU files (checked by "
                                    "hash); options given here are applied on top; or one .fmu to run alone "
                                    "(with --input, --outputs; stop and step default to its DefaultExperiment)")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder (default: runs/<scenario name>); "
                   "a folder that holds a run is refused unless --overwrite")
    p.add_argument("--overwrite", action="store_true", help="replace the run the output folder holds")
    add_override_arguments(p)
    p.add_argument("--input", action="append", default=None, metavar="[COMP=]FILE",
                   help="a CSV signal table (time first, one column per input) driving COMP's inputs, linearly "
                        "interpolated (Real) or held (Integer, Boolean); COMP may be left out for one FMU or a "
                        "scenario of one component; repeatable")
    p.add_argument("--interpolation", choices=("linear", "hold"), default="linear",
                   help="how --input tables are read between rows (default linear; hold: the last row)")
    p.add_argument("--outputs", default=None, metavar="NAMES",
                   help="one FMU run: the variables to record, comma-separated (default: every output)")
    p.add_argument("--mat", action="store_true",
                   help="also write DIR/results.mat (MATLAB: a struct per signal, r.signals.plant.phi.time, "
                        ".values, .unit; also data, names, units as one matrix)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.add_argument("--no-progress", action="store_true", help="never show a progress bar")


def _summary_names(result, scenario_meta: dict) -> list[str]:
    cols = result.columns[1:]
    wanted = scenario_meta.get("summary") if isinstance(scenario_meta, dict) else None
    if not wanted:
        return cols[:6]
    out = []
    for ref in wanted:
        if ref in cols:
            out.append(ref)
        else:
            out += [c for c in cols if c.startswith(ref + "[")]
    return out


def run(args) -> int:
    from ..errors import StepError
    from ..master import run_scenario

    kw = overrides(args)
    target: object = args.scenario
    name = Path(args.scenario).stem
    rerun = _run_json(args.scenario)
    if rerun is not None:
        target, name = _rerun_target(rerun, kw), f"{_recorded_stem(rerun)}-rerun"
        kw = {"strict": kw["strict"]}
        changed = _scenario_changed_since(rerun)
        if changed and not args.quiet:
            print(f"armcosim run: note: {changed} has changed since that run; rerunning the scenario text "
                  f"{rerun} recorded (run {changed} itself to use the changed file)", file=sys.stderr)
    if rerun is None and (Path(args.scenario).suffix.lower() == ".fmu" or args.input or args.outputs):
        strict = kw.pop("strict")
        target, kw = _with_inputs(args, kw)
        kw["strict"] = strict
    out = Path(args.out) if args.out else Path("runs") / name
    try:
        result = run_scenario(target, out=out, overwrite=args.overwrite,
                              progress=False if args.no_progress else None, **kw)
    except KeyboardInterrupt as e:
        from ..signals import exit_code_for, signal_name
        res = getattr(e, "result", None)
        if args.debug:
            raise
        said = str(e) or f"interrupted by {signal_name(exit_code_for(e) - 128)}"
        if res is not None and res.status in ("ok", "terminated"):      # the signal came as it was written
            if args.mat:
                _write_mat(res, out)
            said += f" ({out}/{', also results.mat' if args.mat else ''})"
        elif res is not None:
            if args.mat:
                _write_mat(res, out)
            said += (f"; partial results ({len(res.data)} rows) written to {out}/"
                     f"{' (also results.mat)' if args.mat else ''} (status interrupted)")
        elif args.mat:
            said += "; results.mat not written: nothing was recorded"
        print(f"armcosim run: {said}", file=sys.stderr)     # one line
        return exit_code_for(e)
    except StepError as e:
        res = e.result
        if args.debug:
            raise
        print(f"armcosim run: error: {e}", file=sys.stderr)
        if res is not None:
            if args.mat:
                _write_mat(res, out)
            t_last = f"{res.time[-1]:.9g} s" if len(res.data) else "(no rows)"
            print(f"armcosim run: partial results ({len(res.data)} rows, last t = {t_last}) written to {out}/",
                  file=sys.stderr)
        return 1
    try:
        return _after_the_run(args, result, name, out)
    except KeyboardInterrupt as e:
        from ..signals import exit_code_for, signal_name
        if args.debug:
            raise
        print(f"armcosim run: interrupted by {signal_name(exit_code_for(e) - 128)} after the run finished: "
              f"its results in {out}/ are complete (status {result.status})"
              f"{'' if not args.mat or (out / 'results.mat').exists() else '; results.mat not written'}",
              file=sys.stderr)
        return exit_code_for(e)


def _after_the_run(args, result, name: str, out: Path) -> int:
    """--mat and the summary of a run that finished."""
    if args.mat:
        _write_mat(result, out)
    if not args.quiet:
        md = result.metadata
        exp = md["experiment"]
        wall = md["wall_time_s"]
        n_all = exp["n_steps"]
        n = md.get("steps_taken", n_all)        # the steps that really ran (fewer after a request to stop)
        stopped = md.get("terminated")
        state = (f"ended at t = {stopped['time']:.9g} s: {stopped['component']} asked to terminate"
                 if stopped else "ok")
        steps = f"{n} steps" if n == n_all else f"{n} of {n_all} steps"
        print(f"{name}: {state}, {steps} of {exp['step']:g} s ({exp['algorithm']}) in {wall:.3g} s "
              f"wall ({f'{1e6 * wall / n:.1f} µs/step; ' if n else ''}components {md['component_time_s']:.3g} s, "
              f"master {md['master_time_s']:.3g} s)")
        names = _summary_names(result, md.get("metadata", {}))
        if names:
            print(f"final values at t = {result.time[-1]:.9g} s:")
            w = max(len(n) for n in names)
            for name in names:
                x = result.data[name][-1]
                print(f"  {name:<{w}} = {x!r}" if isinstance(x, str) else f"  {name:<{w}} = {float(x):.6g}")
        print(f"results: {out}/results.csv, {out}/run.json" + (f", {out}/results.mat" if args.mat else ""))
    return 0


def _with_inputs(args, kw: dict):
    """The scenario (or the one FMU, as a scenario of one component) with the --input tables, and what is left of
    the overrides (applied here)."""
    from ..api import load_scenario, load_scenario_text, with_inputs
    from ..errors import ScenarioError

    one_fmu = Path(args.scenario).suffix.lower() == ".fmu"
    if args.outputs and not one_fmu:
        raise ScenarioError(args.scenario, ["--outputs is for a run of one FMU; a scenario records what its "
                                            "[output].variables names"])
    if one_fmu:
        sc = load_scenario_text(document=_one_fmu_document(args, kw), path=_one_fmu_path(args).with_suffix(".toml"),
                                set=kw.get("set"), algorithm=kw.get("algorithm"), fmu_path=kw.get("fmu_path"),
                                check=not args.input)
    else:
        sc = load_scenario(args.scenario, check=False, **kw)
    tables, problems = {}, []
    for text in args.input or ():
        comp, sep, file = text.partition("=")
        if not sep:
            comp, file = None, text
        if comp is None:
            if len(sc.components) != 1:
                problems.append(f"--input {text!r}: the scenario has {len(sc.components)} components "
                                f"({', '.join(sc.component_names)}); expected COMP=FILE")
                continue
            comp = sc.components[0].name
        tables[comp.strip()] = Path(file)
    if problems:
        raise ScenarioError(args.scenario, problems)
    if tables:
        sc = with_inputs(sc, tables, interpolation=args.interpolation, check=False)   # run_scenario checks
    return sc, {}


def _one_fmu_path(args) -> Path:
    from ..errors import ScenarioError
    from ..scenario import find_fmu, fmu_search_path

    path = find_fmu(args.scenario, [Path.cwd()] + fmu_search_path(Path.cwd(), extra=args.fmu_path))
    if path is None:
        raise ScenarioError(args.scenario, [f"file {args.scenario!r} not found (looked in the current folder, "
                                            "--fmu-path, $ARMCOSIM_FMU_PATH and build/fmus/)"])
    return path.absolute()


def _one_fmu_document(args, kw: dict) -> dict:
    """A scenario document running one FMU: its DefaultExperiment (fmpy's defaults where it has none:
    start 0, stop 1, 500 steps) unless --stop/--step, instance named after the file."""
    import re

    from ..master.system import read_component_info
    from fmpy import read_model_description

    path = _one_fmu_path(args)
    read_component_info("fmu", path)           # an untrusted archive: checked before fmpy reads it
    de = read_model_description(str(path), validate=False).defaultExperiment
    start = float(de.startTime) if de is not None and de.startTime is not None else 0.0
    stop = kw.get("stop") or (float(de.stopTime) if de is not None and de.stopTime is not None else start + 1.0)
    step = kw.get("step") or (float(de.stepSize) if de is not None and de.stepSize is not None
                              else (stop - start) / 500)
    name = re.sub(r"[^A-Za-z0-9_-]", "_", path.stem) or "fmu"
    doc: dict = {"experiment": {"start": start, "stop": stop, "step": step},
                 "components": {name: {"fmu": path.name}}}
    if args.outputs:
        doc["output"] = {"variables": [f"{name}.{v.strip()}" for v in args.outputs.split(",") if v.strip()]}
    return doc


def _run_json(arg: str) -> Path | None:
    """The run.json ``arg`` names (the file or a run folder holding one), else ``None``."""
    p = Path(arg)
    if p.is_dir() and (p / "run.json").is_file():
        return p / "run.json"
    if p.suffix.lower() == ".json":
        return p
    return None


def _recorded(run_json: Path) -> dict:
    """The run.json's ``scenario`` table, ``{}`` if unreadable (the rerun itself then says why)."""
    import json

    from ..provenance import MAX_RUN_JSON_BYTES
    from ..safeio import FileRefused, read_regular
    try:       # a regular file, size-capped: never a FIFO (it would hang) nor /dev/zero (issue 26)
        meta = json.loads(read_regular(run_json, "run.json", max_bytes=MAX_RUN_JSON_BYTES))
    except (FileRefused, ValueError):
        return {}
    rec = meta.get("scenario") if isinstance(meta, dict) else None
    return rec if isinstance(rec, dict) else {}


def _recorded_stem(run_json: Path) -> str:
    path = _recorded(run_json).get("path")
    return Path(path).stem if isinstance(path, str) and path else (run_json.parent.name or "run")


def _scenario_changed_since(run_json: Path) -> str | None:
    """The scenario file a run recorded if it still exists but its SHA-256 is not the one
    recorded (edited since), else ``None``."""
    from ..safeio import FileRefused, sha256_file
    recorded = _recorded(run_json)
    path = recorded.get("path")
    if not isinstance(path, str) or not path:
        return None
    try:     # streamed, regular files only, capped: the path is whatever the run.json says
        return path if sha256_file(path, "scenario file") != recorded.get("sha256") else None
    except (FileRefused, OSError):
        return None                          # gone, unreadable or not recorded: nothing to compare


def _rerun_target(run_json: Path, kw: dict):
    """The recorded scenario, with this command line's overrides applied on top."""
    from ..api import with_experiment, with_parameters
    from ..provenance import rerun_scenario

    sc = rerun_scenario(run_json)
    if kw.get("fmu_path"):
        from ..errors import ScenarioError
        raise ScenarioError(str(run_json), ["--fmu-path does not apply to a rerun: it uses the FMU files that ran"])
    if kw.get("set"):
        sc = with_parameters(sc, kw["set"], check=False)
    if any(kw.get(k) is not None for k in ("stop", "step", "algorithm")):
        sc = with_experiment(sc, stop=kw.get("stop"), step=kw.get("step"), algorithm=kw.get("algorithm"),
                             check=False)
    return sc


def _write_mat(result, out: Path) -> None:
    from ..outputs import DirLock
    from ..results import write_mat
    with DirLock(out, what="run folder"):
        write_mat(result, out / "results.mat")
