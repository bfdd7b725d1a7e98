"""Parameter sweeps: grid and random designs over a scenario, run on a process pool or dask.

``armcosim sweep SCENARIO --vary controller.gamma0[2]=150:200:step=10 --vary plant.m_b=normal(2,0.1)x64
--out DIR`` runs the scenario once per design point and writes one row per run to
``DIR/sweep.csv``.

Design
------
Each ``--vary NAME=SPEC`` (``NAME`` is ``instance.variable`` as in ``--set``) is one axis,
either

a grid
    ``a:b:n=N`` (N points from a to b, both included: the values of
    ``numpy.linspace(a, b, N)``), ``a:b:step=S`` or its short form ``a:b:S`` (``a, a+S, ...``
    up to ``b``, the k-th value computed as ``a + k*S``; integers if ``a``, ``b`` and ``S``
    are all written as integers), ``[v1, v2, ...]`` (a TOML list: numbers, booleans) or a
    single value; a vector's base name takes whole vectors, ``[[25, 25], [100, 100]]``;
or a random draw
    ``normal(mu,sigma)xN`` or ``uniform(a,b)xN``: N values drawn with numpy's PCG64 from
    the seed sequence ``(seed, crc32(NAME))``, so a variable's draws depend only on the seed
    and its own name (adding another ``--vary`` does not change them).

**Tied variables**: ``--vary NAME1,NAME2=SPEC`` is one axis that sets several variables:
each of its values goes to all of them (``controller.kp[1],controller.kp[2]=25:100:n=4``:
4 runs, both joints' kp equal), or, a list of one value per variable, one each
(``controller.kp[1],controller.kv[1]=[[25,5],[100,10]]``: 2 runs).

The design is the **full factorial of the axes' grids** (in the order given, the first one
varying slowest) **times the N random draws**: every random variable must have the same N,
and draw i of all random variables together forms one random sample; every grid point is
run with the same N samples (common random numbers). With grids only there are
``prod(len(grid))`` runs; with random variables only, N runs.

Without ``--vary`` the design is the scenario file's ``[sweep]`` table (``vary = {NAME =
SPEC, ...}``, the same specs, and ``seed``); ``--vary`` replaces it as a whole.

Runs, resume, failures
----------------------
Every run is identified by a key: the first 16 hex digits of the SHA-256 of the scenario
file's SHA-256, the varied values and the fixed overrides (``--set``, ``--stop``,
``--step``, ``--algorithm``). Every finished run is appended (one line, fsync) to
``DIR/sweep.journal``, from which ``DIR/sweep.csv`` is derived; a run whose key the journal
holds is skipped, so rerunning the same command (after a crash, a kill or Ctrl-C too) only runs
what is missing (``--retry-failed`` also reruns the failed ones). A second sweep into a folder
in use is refused; a later one merges its rows by key; ``--overwrite`` starts a new table. A run that fails (invalid value, FMU error, non-finite value,
even a crashed worker process) gets a row with ``status = failed`` and the message; the
other runs go on. The FMUs are not part of the key: after rebuilding them with different
behaviour, use a new ``--out``.

Where runs execute
------------------
Each run executes in a worker process that owns its FMU instances (pythonfmu slaves share
the interpreter of the process that loads them): ``--workers N`` is a
:class:`concurrent.futures.ProcessPoolExecutor` with the ``spawn`` start method,
``--dask-local N`` a dask.distributed ``LocalCluster`` of N single-threaded worker
processes, ``--scheduler tcp://HOST:PORT`` an existing dask cluster (its workers need
armcosim installed, ``--nthreads 1``, and the scenario and FMU folders at the same paths).
All three run the same task function, :func:`run_one`. ``--workers 0`` runs in this
process, one run after the other. The master extracts each FMU once per process and keeps
the folder until the process exits, which pythonfmu needs: it keeps the slave modules it
imported from that folder in ``sys.modules`` for the process lifetime.

Columns of ``sweep.csv``
------------------------
``run`` (index in the design), ``key``, ``status`` (ok/failed), ``message``, ``wall_s``
(worker wall time of the run, including loading the scenario), ``t_end`` (last time
reached), one column per varied variable (a vector varied as a whole: one per element),
then the metric columns of :func:`summarize`: those of the paper that recognises the system (the papers offer them
through :func:`armcosim.papers.sweep_metrics`, e.g.
:mod:`armcosim.papers.fotouhi1999.sweep_metrics`), else the final values of the scenario's
``[metadata].summary`` variables; then the user's metrics (``sweep(..., metrics=...)``).
"""
from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import sys
import time
import uuid
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import ArmCosimError, ScenarioWarning
from .design import SweepSpecError, axis_name, design, run_key, split_names, varied_names
from .table import BASE_COLUMNS, SweepResult, read_table, sort_rows, table_columns, write_table
from .journal import Journal
from ..outputs import atomic_write, prepare_output_dir

__all__ = ["JOURNAL_NAME", "SWEEP_FILES", "check_design", "file_design", "plan", "run_one", "summarize", "sweep"]

log = logging.getLogger("armcosim.sweep")

#: Rewrite sweep.csv at most this often while runs complete (s); always at the end.
_WRITE_EVERY_S = 2.0
_MAX_MESSAGE = 2000
#: The journal of finished runs (the source of truth; sweep.csv is derived from it).
JOURNAL_NAME = "sweep.journal"
#: What ``overwrite`` removes (only these; per-run folders under runs/ are replaced run by run).
SWEEP_FILES = (JOURNAL_NAME, "sweep.csv", "sweep.json")


# --------------------------------------------------------------------------- one run (worker side)


def summarize(result, system) -> dict[str, Any]:
    """Summary metrics of one run (the metric columns of ``sweep.csv``).

    The first paper that recognises the system gives the metrics
    (:func:`armcosim.papers.sweep_metrics`); for any other system (or a run with no rows),
    ``final:<column>`` of the scenario's ``[metadata].summary`` variables.

    Parameters
    ----------
    result : SimulationResult
    system : System
        The resolved system of the run (for the true parameter values and events).
    """
    from ..papers import sweep_metrics

    data = result.data
    if len(data):
        metrics = sweep_metrics(result, system)
        if metrics is not None:
            return metrics
    out: dict[str, Any] = {}
    meta = system.scenario.metadata or {}
    for ref in meta.get("summary", ()) if isinstance(meta, Mapping) else ():
        for col in [c for c in data.dtype.names if c == ref or c.startswith(ref + "[")]:
            out[f"final:{col}"] = float(data[col][-1]) if len(data) else math.nan
    return out


def _user_metrics(metrics: Mapping[str, Any] | None, result, row: dict[str, Any]) -> None:
    """The user's ``{name: callable(result) -> float}`` columns of one run; a metric that
    raises or returns no number gets ``nan`` and fails the row with its message (the other
    metrics are still computed)."""
    errors = []
    for name, fn in (metrics or {}).items():
        try:
            value = fn(result)
            shape = getattr(value, "shape", ())
            if shape != () or isinstance(value, (str, bytes)) or value is None:
                raise TypeError(f"expected a number (float), got {type(value).__name__}"
                                + (f" of shape {shape}" if shape != () else f" {value!r}"))
            row[name] = float(value)
        except Exception as e:  # noqa: BLE001 - recorded in the row, the sweep goes on
            row[name] = math.nan
            errors.append(f"metric {name!r}: {type(e).__name__}: {e}")
    if errors:
        row["status"] = "failed"
        row["message"] = _one_line("; ".join(([row["message"]] if row["message"] else []) + errors))


def _metric_problems(metrics: Any, workers: int | None, dask: Any) -> list[str]:
    """User metrics: a mapping of column name -> callable; for a process pool each must
    pickle (by reference: a function defined with ``def`` at module level of an importable
    module), dask sends them with cloudpickle, ``workers=0`` calls them here."""
    if metrics is None:
        return []
    if not isinstance(metrics, Mapping):
        return [f"metrics: expected a mapping of column name -> callable(result) -> float, "
                f"got {type(metrics).__name__}"]
    problems = []
    for name, fn in metrics.items():
        if not isinstance(name, str) or not name:
            problems.append(f"metrics: expected column names as non-empty strings, got {name!r}")
        elif not callable(fn):
            problems.append(f"metrics[{name!r}]: expected a callable(result) -> float, got {type(fn).__name__}")
        elif dask is None and workers != 0:
            problems += _picklable(name, fn)
    return problems


def _picklable(name: str, fn: Any) -> list[str]:
    import pickle

    how = ("define it with def at module level in an importable module, or run with workers=0 (in this "
           "process) or on dask (which sends it with cloudpickle)")
    try:
        pickle.dumps(fn)
    except Exception as e:  # noqa: BLE001 - pickle raises several types
        return [f"metrics[{name!r}]: {getattr(fn, '__qualname__', fn)!r} cannot be sent to the process pool's "
                f"workers ({type(e).__name__}: {e}); {how}"]
    mod = sys.modules.get(getattr(fn, "__module__", None) or "")
    if getattr(fn, "__module__", None) == "__main__" and not _main_is_a_file(mod):
        return [f"metrics[{name!r}]: {fn.__qualname__!r} is defined in a __main__ that is no file (python -c, a "
                f"script on stdin, an interactive session), which the process pool's workers (spawned) cannot "
                f"import; {how}"]
    return []


def _main_is_a_file(main: Any) -> bool:
    """True when ``__main__`` is a script file the spawned workers can import again (not
    ``python -c``, an interactive session or a script read from stdin, ``python3 - <<EOF``)."""
    path = getattr(main, "__file__", None)
    return bool(path) and os.path.isfile(path)


@contextlib.contextmanager
def _spawnable_main():
    """While the pool spawns workers: a ``__main__`` that is no file (``__file__ == '<stdin>'``)
    shows no ``__file__``, so that multiprocessing does not make each worker run it again (it
    cannot: every worker died at start-up, and each run was reported as a crash)."""
    main = sys.modules.get("__main__")
    hide = main is not None and getattr(main, "__file__", None) and not _main_is_a_file(main)
    saved = main.__dict__.pop("__file__") if hide else None
    try:
        yield
    finally:
        if hide:
            main.__file__ = saved


def _one_line(text: str) -> str:
    text = " | ".join(line.strip() for line in str(text).splitlines() if line.strip())
    return text if len(text) <= _MAX_MESSAGE else text[:_MAX_MESSAGE - 3] + "..."


def run_one(task: Mapping[str, Any], *, stop: list | None = None) -> dict[str, Any]:
    """Run one design point; never raises for a failing run (the row says why).

    This is the task function of every backend (process pool, dask, in-process).

    Parameters
    ----------
    task : mapping
        ``index``, ``key``, ``scenario`` (path), ``set`` (all overrides: fixed and varied),
        ``metrics`` (``{column: callable(result) -> float}`` or None),
        ``stop``, ``step``, ``algorithm``, ``fmu_path`` (list of folders or None),
        ``per_run_dir`` (folder for ``results.csv``/``run.json`` of this run, or None),
        ``quiet_logs`` (silence the ``armcosim`` loggers in this process: the message of a
        failing run is in its row).

    Returns
    -------
    dict
        The row: :data:`BASE_COLUMNS` and the metrics of :func:`summarize`.
    """
    from ..errors import StepError
    from ..master import Execution, check_scenario

    if task.get("quiet_logs"):
        logging.getLogger("armcosim").setLevel(logging.CRITICAL)
    w0 = time.perf_counter()
    row: dict[str, Any] = {"run": task["index"], "key": task["key"], "status": "ok", "message": "",
                           "wall_s": math.nan, "t_end": math.nan}
    result = system = None
    try:
        with warnings.catch_warnings():     # warned once, when the sweep checked its base scenario
            warnings.simplefilter("ignore", ScenarioWarning)
            system = check_scenario(task["scenario"], stop=task.get("stop"), step=task.get("step"),
                                    algorithm=task.get("algorithm"), set=dict(task["set"]),
                                    fmu_path=task.get("fmu_path"))
        with Execution(system, progress=False, stop=stop) as ex:
            result = ex.run()
    except StepError as e:
        row["status"], row["message"] = "failed", _one_line(e)
        result = e.result
    except ArmCosimError as e:
        row["status"], row["message"] = "failed", _one_line(e)
    except Exception as e:  # noqa: BLE001 - recorded in the row; one run must not stop the sweep
        row["status"], row["message"] = "failed", _one_line(f"{type(e).__name__}: {e}")
    if result is not None and len(result.data):
        row["t_end"] = float(result.data["time"][-1])
        if row["status"] == "ok":
            try:
                row.update(summarize(result, system))
            except Exception as e:  # noqa: BLE001
                row["status"], row["message"] = "failed", _one_line(f"summary metrics failed: {type(e).__name__}: {e}")
            _user_metrics(task.get("metrics"), result, row)
        if task.get("per_run_dir"):
            try:
                result.save(task["per_run_dir"])
            except OSError as e:
                row["message"] = _one_line(f"{row['message']} (per-run CSV not written: {e})".strip())
    row["wall_s"] = time.perf_counter() - w0
    return row


def _failed_row(task: Mapping[str, Any], message: str) -> dict[str, Any]:
    return {"run": task["index"], "key": task["key"], "status": "failed", "message": _one_line(message),
            "wall_s": math.nan, "t_end": math.nan}


def _pool_worker_init(scratch: str | None = None) -> None:
    """Pool workers: quiet logs; SIGINT/SIGTERM/SIGHUP/SIGQUIT are the parent's to handle (it kills the
    workers); a worker whose parent dies (even by SIGKILL) is killed by the kernel (Linux
    ``PR_SET_PDEATHSIG``).  ``scratch``: the parent's folder for the workers' temporary files (FMU
    extraction): a worker killed mid-run cannot remove its own, the parent removes them all."""
    import signal
    import tempfile

    from ..signals import HANDLED

    logging.getLogger("armcosim").setLevel(logging.CRITICAL)
    for sig in HANDLED:
        signal.signal(sig, signal.SIG_IGN)           # a terminal's Ctrl-C reaches the whole group, and so
                                                     # does `kill -TERM -PGID`: the parent decides
    if scratch is not None:
        os.environ["TMPDIR"] = scratch
        tempfile.tempdir = scratch
    _die_with_parent()


def _die_with_parent() -> None:
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        if os.getppid() == 1:           # the parent died before prctl: do not linger
            os._exit(1)
    except (OSError, AttributeError):
        pass


# --------------------------------------------------------------------------- the sweep


def _fmu_search_path(fmu_path) -> list[str] | None:
    dirs = [str(Path(d).resolve()) for d in (fmu_path or ())]
    dirs += [str(Path(d).resolve()) for d in os.environ.get("ARMCOSIM_FMU_PATH", "").split(os.pathsep) if d]
    return list(dict.fromkeys(dirs)) or None


def _check_names(system, names: Sequence[str]) -> list[str]:
    problems = []
    comps = {c.name: c for c in system.components}
    for name in names:
        inst, var = name.split(".", 1)
        c = comps.get(inst)
        if c is None:
            problems.append(f"--vary {name}: no component {inst!r} in the scenario (components: "
                            f"{', '.join(comps)})")
        elif var not in c.variables and not any(v.startswith(var + "[") for v in c.variables):
            import difflib
            near = difflib.get_close_matches(var, list(c.variables), n=1)
            problems.append(f"--vary {name}: {c.fmu_path.name} has no variable {var!r}"
                            + (f" (did you mean {near[0]!r}?)" if near else ""))
        elif var in c.variables and c.variables[var].causality not in ("parameter", "input"):
            problems.append(f"--vary {name}: {var!r} is an {c.variables[var].causality}, expected a parameter")
    return problems


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def check_design(system, points: Sequence[Mapping[str, Any]], ties: Sequence[Sequence[str]] = ()) -> list[str]:
    """Every value of every design point checked against the FMU's variable (type, min/max,
    a vector's base name given a list of one value per element), before anything runs.

    ``ties`` are the axes that set several variables (``("controller.kp[1]", "controller.kp[2]")``):
    a list value that fits neither the tie (one entry per variable) nor the variables (one
    entry per element) is reported once for the axis."""
    from ..master.system import check_value, expand

    comps = {c.name: c for c in system.components}
    problems: list[str] = []
    seen: set[tuple[str, str]] = set()

    def n_elements(name: str) -> int:
        inst, var = name.split(".", 1)
        return len(expand(comps[inst], var) or ()) if inst in comps else 0

    ties = [tuple(t) for t in ties if len(t) > 1]
    for i, point in enumerate(points, start=1):
        skip: set[str] = set()
        for tie in ties:
            value = point.get(tie[0])
            if (not isinstance(value, (list, tuple)) or any(point.get(n) != value for n in tie[1:])
                    or not all(n_elements(n) == 1 for n in tie)):
                continue                     # split one each, or whole vectors: checked per variable below
            skip.update(tie)
            example = "[v1, v2]" if len(tie) == 2 else f"[v1, ..., v{len(tie)}]"
            if (",".join(tie), repr(value)) not in seen:
                seen.add((",".join(tie), repr(value)))
                problems.append(f"--vary {','.join(tie)}: run {i} gives {_plural(len(value), 'value')} {value!r} "
                                f"to {len(tie)} tied scalar variables; give one value for all of them or a list of "
                                f"one value per variable ({example})")
        for name, value in point.items():
            if name in skip or (name, repr(value)) in seen:
                continue
            seen.add((name, repr(value)))
            inst, var = name.split(".", 1)
            info = comps.get(inst)
            elems = expand(info, var) if info is not None else None
            if not elems:
                continue                     # unknown names are reported by _check_names
            many = isinstance(value, (list, tuple))
            if len(elems) > 1 and not many:
                if (name, "vector") not in seen:
                    seen.add((name, "vector"))
                    both = ",".join(f"{inst}.{e}" for e in elems)
                    problems.append(f"--vary {name}: {var} is a vector of {len(elems)} elements "
                                    f"({', '.join(elems)}); vary its elements by name (--vary {inst}.{elems[0]}=...), "
                                    f"all of them together (--vary {both}=SPEC) or whole vectors "
                                    f"(--vary '{name}=[[v1, v2], [w1, w2]]')")
                continue
            values = list(value) if many else [value]
            if len(values) != len(elems):
                problems.append(f"--vary {name}: run {i} gives {_plural(len(values), 'value')} {value!r}, {var} has "
                                f"{_plural(len(elems), 'element')} ({', '.join(elems)})")
                continue
            for e, v in zip(elems, values):
                bad = check_value(info.variables[e], v)
                if bad:
                    if info.variables[e].type in ("Integer", "Enumeration") and isinstance(v, float):
                        bad += (" (a grid a:b:n=N gives integers only when a, b and every point are whole; "
                                "write a:b:step=1 or a list of integers)")
                    problems.append(f"--vary {name}: run {i} ({inst}.{e} = {v!r}): {bad}")
    return problems


def plan(scenario: str | os.PathLike, vary: Mapping[Any, Any] | None = None, *, seed: int | None = None,
         stop: float | None = None, step: float | None = None, algorithm: str | None = None,
         set: Mapping[str, Any] | None = None, fmu_path: Sequence[str | os.PathLike] | None = None,
         strict: bool = False):
    """The design points and the resolved base system, every point checked (what
    ``armcosim sweep --dry-run`` shows and :func:`sweep` runs); ``SweepSpecError`` lists
    every bad name or value before anything runs.  Without ``vary``, the design of the
    scenario file's ``[sweep]`` table."""
    points, base, _, _ = _prepare(scenario, vary, seed, stop, step, algorithm, dict(set or {}),
                                  _fmu_search_path(fmu_path), strict=strict)
    return points, base


def _fixed_too(name: str, fixed_set) -> bool:
    """Whether ``--set`` also sets the varied ``name``: the same name, its vector (``c.kp`` for
    ``c.kp[1]``) or one of its elements (``c.kp[2]`` for ``c.kp``), as the vector rule says."""
    base = name.split("[", 1)[0]
    return any(f == name or f == base or f.split("[", 1)[0] == name for f in fixed_set)


def _prepare(scenario, vary, seed, stop, step, algorithm, fixed_set, search, *, strict=False):
    """``(points, base system, vary, seed)``: the design (given, or the file's ``[sweep]``),
    the scenario checked with the fixed overrides, every point checked against the FMUs."""
    from ..master import check_scenario

    points = design(vary, seed=seed or 0) if vary is not None else None   # cheap problems first
    base = check_scenario(Path(scenario).resolve(), stop=stop, step=step, algorithm=algorithm,
                          set=fixed_set or None, fmu_path=search, strict=strict)
    from_file = vary is None
    if from_file:
        vary, seed, points = file_design(base.scenario, seed)
    problems = [f"{', '.join(clash)}: both varied and fixed by set; drop one"
                for clash in [[k for k in varied_names(vary) if _fixed_too(k, fixed_set)]] if clash]
    problems = (problems or _check_names(base, varied_names(vary))
                or check_design(base, points, [split_names(k) for k in vary]))
    if problems and from_file:                  # said of the file's [sweep].vary, not of a --vary never given
        at = _file_at(base.scenario)
        problems = [_file_place(p, at) for p in problems]
    if problems:
        raise SweepSpecError(problems)          # every design point checked before the first run
    return points, base, vary, seed or 0


_FILE_KEYS = ("vary", "seed")


def file_design(scenario, seed: int | None = None):
    """``(vary, seed, points)`` of a scenario's ``[sweep]`` table::

        [sweep]
        seed = 1                                    # optional (default 0; --seed wins)
        [sweep.vary]
        "plant.m_b" = "normal(2,0.1)x16"
        "controller.kp[1],controller.kp[2]" = "25:100:n=4"    # tied: one axis, both set
        "controller.kv" = [[5, 5], [10, 10]]                  # whole vectors

    Problems name the file, its line and the key.
    """
    doc = scenario.document or {}
    table = doc.get("sweep")
    fname = Path(scenario.path).name
    at = _file_at(scenario)

    if table is None:
        raise SweepSpecError([f"nothing to vary: give --vary NAME=SPEC, or a [sweep] table with vary = {{...}} "
                              f"in {fname}"])
    problems = []
    if not isinstance(table, Mapping):
        raise SweepSpecError([f"{at('[sweep]')}: expected a table, got {type(table).__name__}"])
    for key in table:
        if key not in _FILE_KEYS:
            import difflib
            near = difflib.get_close_matches(key, _FILE_KEYS, n=1)
            problems.append(f"{at(f'[sweep].{key}')}: unknown key" + (f" (did you mean {near[0]!r}?)" if near else "")
                            + f"; allowed keys: {', '.join(_FILE_KEYS)}")
    vary = table.get("vary")
    if not isinstance(vary, Mapping) or not vary:
        problems.append(f"{at('[sweep].vary')}: expected a table of NAME = SPEC (at least one), got {vary!r}")
    file_seed = table.get("seed", 0)
    if isinstance(file_seed, bool) or not isinstance(file_seed, int):
        problems.append(f"{at('[sweep].seed')}: expected an integer, got {file_seed!r}")
    if problems:
        raise SweepSpecError(problems)
    vary = {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in vary.items()}
    seed = file_seed if seed is None else seed
    try:
        points = design(vary, seed=seed)
    except SweepSpecError as e:
        raise SweepSpecError([_file_place(p, at) for p in e.problems]) from None
    return vary, seed, points


def _file_at(scenario):
    """``at(where) -> "file.toml: line N: where"`` for a place in the scenario file."""
    from ..scenario.lines import line_of

    lines = scenario.lines or {}
    fname = Path(scenario.path).name

    def at(where: str) -> str:
        line = line_of(lines, where)
        return f"{fname}: " + (f"line {line}: " if line else "") + where
    return at


def _file_place(problem: str, at) -> str:
    """``--vary NAME: ...`` said of the file's ``[sweep].vary."NAME"`` (with its line)."""
    if problem.startswith("--vary "):
        axis, _, rest = problem[len("--vary "):].partition(": ")
        return f"{at(f'[sweep].vary.{axis}')}: {rest}"
    return problem


def _element_columns(system, names: Sequence[str]) -> dict[str, list[str]]:
    """The table columns of each varied variable: a vector varied as a whole gets one per element."""
    from ..master.system import expand

    comps = {c.name: c for c in system.components}
    out = {}
    for name in names:
        inst, var = name.split(".", 1)
        elems = expand(comps[inst], var) if inst in comps else None
        out[name] = [f"{inst}.{e}" for e in elems] if elems and len(elems) > 1 else [name]
    return out


def _row_values(point: Mapping[str, Any], columns: Mapping[str, list[str]]) -> dict[str, Any]:
    out = {}
    for name, value in point.items():
        cols = columns.get(name, [name])
        if len(cols) > 1 and isinstance(value, (list, tuple)):
            out.update(zip(cols, value))
        else:
            out[name] = value
    return out


def sweep(scenario: str | os.PathLike, vary: Mapping[Any, Any] | None = None, *,
          out: str | os.PathLike | None = None, seed: int | None = None, workers: int | None = None,
          dask: Any = None, metrics: Mapping[str, Any] | None = None, stop: float | None = None,
          step: float | None = None, algorithm: str | None = None, set: Mapping[str, Any] | None = None,
          fmu_path: Sequence[str | os.PathLike] | None = None, per_run_csv: bool = False,
          retry_failed: bool = False, progress: bool | None = None, overwrite: bool = False,
          strict: bool = False, merge: bool = False) -> SweepResult:
    """Run a scenario over a design; return (and write to ``out/sweep.csv``) the results table.

    Parameters
    ----------
    scenario : path-like
        The scenario TOML file.
    vary : mapping of axis to spec, optional
        ``{"controller.gamma0[2]": "150:200:step=10", "plant.m_b": "normal(2,0.1)x64"}`` (see
        the module docstring for the specs, ties and how they combine) or sequences of values
        (grids). Default: the scenario file's ``[sweep]`` table (:func:`file_design`).
    out : path-like, optional
        Folder of ``sweep.csv`` (and ``sweep.json``, ``runs/``); needed to resume.
    seed : int, optional
        Seed of the random draws (default: the file's ``[sweep].seed``, else 0: the same
        command draws the same values).
    workers : int, optional
        Size of the process pool (default: ``os.cpu_count()``); 0 runs in this process.
    dask : int, str or distributed.Client, optional
        Run on dask instead: an int is a ``LocalCluster`` of that many single-threaded
        worker processes (closed at the end), a str a scheduler address, a ``Client`` is
        used as is. Exclusive with ``workers``.
    metrics : mapping of str to callable, optional
        User metrics: ``{"column": f}`` with ``f(result) -> float`` called on each finished
        run's :class:`~armcosim.results.SimulationResult`; one column each, after the
        built-in ones. A metric that raises (or returns no number) gives ``nan`` and marks
        that row failed with its message; the sweep goes on. On the process pool each ``f``
        must pickle (a ``def`` at module level of an importable module; a lambda is refused
        before anything runs); dask (cloudpickle) and ``workers=0`` take any callable. The
        metric names are part of the run keys (rows without them are run again).
    stop, step, algorithm, set, fmu_path
        Fixed overrides, as for :func:`armcosim.run_scenario`.
    per_run_csv : bool
        Also write ``out/runs/<run>-<key>/results.csv`` and ``run.json`` of every run.
    retry_failed : bool
        Rerun the runs that ``sweep.csv`` records as failed.
    progress : bool or None
        tqdm progress bar; None: only on a terminal.
    overwrite : bool
        Start a new table: remove ``sweep.journal``, ``sweep.csv`` and ``sweep.json`` first
        (default: keep every row they hold; runs already there are skipped).
    strict : bool
        Unfed inputs of the scenario (with the fixed overrides) are errors, as for
        :func:`armcosim.run_scenario` (default: warned once, before the first run).
    merge : bool
        Add this sweep's runs to a folder that holds a *different* design (another
        ``vary``, seed or fixed overrides, or the scenario file edited since), which is
        refused otherwise: a folder holds one design of one scenario text.  Merged rows
        carry ``design`` (its number in ``sweep.json``'s ``designs``) and
        ``scenario_sha256``.

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepSpecError
        Invalid ``vary`` specs or options (nothing was run).
    ScenarioError
        The scenario itself (with the fixed overrides) is invalid (nothing was run).
    """
    from ..signals import deferred_signals

    from .._args import need_mapping, need_path
    from ..errors import ArgumentError
    from ..scenario import Scenario

    if isinstance(scenario, Scenario):
        raise ArgumentError("sweep: scenario: expected the scenario file's path (each run starts from the file, in "
                            "its worker), got a Scenario object; pass its path, with changes as set=, stop=, step=")
    need_path("sweep", "scenario", scenario)
    need_mapping("sweep", "vary", vary, example='{"controller.kp": "100:400:n=4"}', tuple_keys=True)
    need_mapping("sweep", "metrics", metrics, example='{"peak": f}')
    need_mapping("sweep", "set", set, example='{"plant.m_b": 3.0}')
    w0 = time.perf_counter()
    problems = []
    if workers is not None and dask is not None:
        problems.append("give either workers (a process pool) or dask, not both")
    if workers is not None and (not isinstance(workers, int) or workers < 0):
        problems.append(f"workers: expected an integer >= 0, got {workers!r}")
    if per_run_csv and out is None:
        problems.append("per_run_csv needs out (the folder to write the runs into)")
    fixed_set = dict(set or {})
    problems += _metric_problems(metrics, workers, dask)
    if problems:
        raise SweepSpecError(problems)
    scenario_path = Path(scenario).resolve()
    search = _fmu_search_path(fmu_path)
    points, base, vary, seed = _prepare(scenario_path, vary, seed, stop, step, algorithm, fixed_set, search,
                                        strict=strict)
    elements = _element_columns(base, varied_names(vary))
    clash = [m for m in metrics or {} if m in BASE_COLUMNS or any(m in c for c in elements.values())]
    if clash:
        raise SweepSpecError([f"metrics: {m!r} is also a column of the table (base or varied); rename it"
                              for m in clash])
    fixed = {"set": fixed_set, "stop": stop, "step": step, "algorithm": algorithm}
    if metrics:
        fixed["metrics"] = sorted(metrics)     # a row without a metric asked for now is not done
    sha = base.scenario.sha256
    out_dir = Path(out) if out is not None else None
    table_path = out_dir / "sweep.csv" if out_dir is not None else None
    lock = journal = None
    with deferred_signals() as flag:      # from here on a signal stops the sweep cleanly
        if out_dir is not None:
            lock, journal = _open_folder(out_dir, table_path, overwrite)
        try:
            designs = _designs(out_dir, journal, _design_of(sha, vary, seed, fixed, len(points)), merge)
            return _sweep_locked(points, scenario_path, search, sha, fixed, fixed_set, vary, seed, workers, dask,
                                 stop, step, algorithm, per_run_csv, retry_failed, progress, out_dir, table_path,
                                 journal, w0, flag, elements, dict(metrics or {}), designs,
                                 units=_variable_units(base))
        finally:
            if journal is not None:
                journal.close()
            if lock is not None:
                lock.release()


def _design_of(sha: str, vary, seed, fixed, size: int) -> dict:
    """What makes a sweep this sweep: the scenario text (its hash), the design and the fixed overrides."""
    vary_text = {axis_name(k): (v if isinstance(v, str) else list(v)) for k, v in vary.items()}
    return json.loads(json.dumps({"scenario_sha256": sha, "vary": vary_text, "seed": seed, "fixed": fixed,
                                  "design_size": size}, default=str))


def _same_design(a: Mapping, b: Mapping) -> bool:
    return all(a.get(k) == b.get(k) for k in ("scenario_sha256", "vary", "seed", "fixed"))


def _designs(out_dir: Path | None, journal, design: dict, merge: bool) -> tuple[list[dict], int]:
    """``(designs, index)``: the designs the folder's ``sweep.json`` records with this one, and this
    one's number.  A folder holding runs of a different design is refused unless ``merge``."""
    if out_dir is None or journal is None or not journal.rows:
        return [design], 0
    try:
        known = json.loads((out_dir / "sweep.json").read_text())
    except (OSError, ValueError):
        return [design], 0                  # rows without a readable sweep.json (an older armcosim): resume
    if not isinstance(known, dict):
        return [design], 0
    earlier = known.get("designs") if isinstance(known.get("designs"), list) else [
        {k: known.get(k) for k in ("scenario_sha256", "vary", "seed", "fixed", "design_size")}]
    for i, d in enumerate(earlier):
        if isinstance(d, Mapping) and _same_design(d, design):
            return [*earlier[:i], design, *earlier[i + 1:]], i
    if not merge:
        from ..outputs import OutputError
        last = earlier[-1] if earlier and isinstance(earlier[-1], Mapping) else {}
        what = ("the scenario file has changed since (its text hashes differently)"
                if last.get("scenario_sha256") != design["scenario_sha256"] else
                "its design differs (" + ", ".join(k for k in ("vary", "seed", "fixed")
                                                   if last.get(k) != design[k]) + ")")
        raise OutputError(out_dir, f"holds the runs of a different sweep: {what}; a sweep folder holds one design of "
                                   f"one scenario text. Choose another --out for a new folder, give --overwrite to "
                                   f"start this one afresh, or --merge (Python: merge=True) to add these runs to it")
    return [*earlier, design], len(earlier)


def _open_folder(out_dir: Path, table_path: Path, overwrite: bool):
    """Check, lock and open the sweep folder: ``(lock, journal)``."""
    journal = None
    # checked and locked before anything runs; existing rows are kept (merged by key)
    # unless overwrite: see armcosim.outputs for the policy
    lock = prepare_output_dir(out_dir, existing=SWEEP_FILES if overwrite else (), overwrite=overwrite,
                              what="sweep folder")
    try:
        if (out_dir / "runs").is_symlink():     # per-run folders are made here, never through a planted link
            from ..outputs import OutputError
            raise OutputError(out_dir / "runs", "is a symbolic link, not a folder armcosim made; refusing to "
                                                "write through it (remove it)")
        journal = Journal(out_dir / JOURNAL_NAME).open()
        if not journal.rows and table_path.is_file():   # a table written before the journal existed
            for r in read_table(table_path):
                if r.get("key"):
                    journal.append(r["key"], r)
    except BaseException:
        if journal is not None:
            journal.close()
        lock.release()
        raise
    return lock, journal


def _sweep_locked(points, scenario_path, search, sha, fixed, fixed_set, vary, seed, workers, dask, stop, step,
                  algorithm, per_run_csv, retry_failed, progress, out_dir, table_path, journal, w0, flag, elements,
                  metrics, designs=None, *, units):
    from ..signals import Interrupted

    designs, this = designs or ([_design_of(sha, vary, seed, fixed, len(points))], 0)
    merged = len(designs) > 1

    existing = list(journal.rows.values()) if journal is not None else []
    done = {r["key"]: r for r in existing if r.get("key")}
    tasks, notes, seen = [], [], {}  # ('set' is the overrides argument here)
    skipped = 0
    for i, p in enumerate(points):
        key = run_key(sha, p, fixed)
        if key in seen:
            notes.append(f"design point {i} repeats an earlier point ({p}); run once")
            continue
        seen[key] = i
        prev = done.get(key)
        if prev is not None and _false_failure(prev):
            prev = None                 # recorded by an older armcosim: an interrupt, not a failure of the run
        if prev is not None and not (retry_failed and prev.get("status") != "ok"):
            skipped += 1
            continue
        tasks.append({"index": i, "key": key, "scenario": str(scenario_path), "set": {**fixed_set, **p},
                      "stop": stop, "step": step, "algorithm": algorithm, "fmu_path": search,
                      "per_run_dir": str(out_dir / "runs" / f"{i:05d}-{key}") if per_run_csv else None,
                      "quiet_logs": True, "metrics": metrics or None,
                      "_values": {**({"design": this, "scenario_sha256": sha} if merged else {}),
                                  **_row_values(p, elements)}})
    rows = {r["key"]: r for r in existing if r.get("key")}
    if merged:      # the rows of the first design, from before the merge, say which they are
        first = designs[0].get("scenario_sha256")
        for k, r in rows.items():
            if "design" not in r or r.get("design") in ("", None):
                rows[k] = {**r, "design": 0, "scenario_sha256": first}
    varied = [c for n in varied_names(vary) for c in elements[n]]
    if out_dir is not None:
        atomic_write(out_dir / "sweep.json", json.dumps({
            "scenario": str(scenario_path), "scenario_sha256": sha, "vary": {axis_name(k): (v if isinstance(v, str) else list(v))
                                                                            for k, v in vary.items()},
            "seed": seed, "fixed": fixed, "design_size": len(points), "combination":
                "full factorial of the grids x the random draws (draw i of every random variable is sample i)",
            "backend": _backend_name(workers, dask), "argv": sys.argv,
            "units": units, **({"designs": designs, "design": this} if merged else {})}, indent=2,
            default=str) + "\n")
    last_write = [time.perf_counter()]
    ran = [0]

    def record(task, row):
        row = {**{k: v for k, v in task["_values"].items()}, **row}
        if journal is not None:
            journal.append(task["key"], row)          # on disk before it counts as done
        rows[task["key"]] = row
        ran[0] += 1
        now = time.perf_counter()
        if table_path is not None and now - last_write[0] >= _WRITE_EVERY_S:
            _flush()
            last_write[0] = now

    def _flush():
        ordered = sort_rows(list(rows.values()))
        write_table(table_path, ordered, table_columns(ordered, varied))

    bar = _bar(len(tasks), progress, scenario_path.stem)
    interrupted = False
    try:
        if tasks:
            if dask is not None:
                _run_dask(tasks, dask, record, bar, flag)
            elif workers == 0:
                _run_serial(tasks, record, bar, flag)
            else:
                _run_pool(tasks, workers or os.cpu_count() or 1, record, bar, flag)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        if table_path is not None and (ran[0] or not table_path.exists()):
            _flush()
    if interrupted or flag[0]:
        where = f"; the {len(rows)} finished runs are in {journal.path}: rerun the same command to resume" \
            if journal is not None else ""
        raise Interrupted(flag[0], f"sweep interrupted after {ran[0]} runs of {len(tasks)}{where}")
    ordered = sort_rows(list(rows.values()))
    return SweepResult(rows=ordered, columns=table_columns(ordered, varied), path=table_path, ran=ran[0],
                       skipped=skipped, failed=sum(1 for r in ordered if r.get("status") != "ok"),
                       wall_s=time.perf_counter() - w0, design_size=len(points), notes=notes)


def _variable_units(system) -> dict[str, str]:
    """``{instance.variable: unit}`` of every variable of the system that declares a unit (what
    ``sweep.json`` records for the axes and metrics of ``armcosim plot SWEEP_DIR``)."""
    return {f"{info.name}.{v.name}": v.unit for info in system.components for v in info.variables.values()
            if v.unit}


def _false_failure(row: Mapping[str, Any]) -> bool:
    """A row that says 'failed' because Ctrl-C landed inside a pythonfmu slave (before the
    signal handling of :mod:`armcosim.signals`): the run was interrupted, not failed."""
    return row.get("status") != "ok" and "KeyboardInterrupt" in str(row.get("message", ""))


def _backend_name(workers, dask) -> str:
    if dask is not None:
        return f"dask LocalCluster({dask})" if isinstance(dask, int) else f"dask {dask}"
    return "in-process" if workers == 0 else f"process pool ({workers or os.cpu_count()} workers, spawn)"


def _bar(total: int, progress: bool | None, desc: str):
    if progress is False or total == 0:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=f"sweep {desc}", unit="run", disable=None if progress is None else False,
                dynamic_ncols=True)


def _tick(bar, row) -> None:
    if bar is not None:
        bar.update(1)
        if row.get("status") != "ok":
            bar.set_postfix_str("failures recorded", refresh=False)


def _task_for_worker(task):
    return {k: v for k, v in task.items() if not k.startswith("_")}


def _run_serial(tasks, record, bar, flag) -> None:
    for task in tasks:
        if flag[0]:
            return
        t = _task_for_worker(task)
        t["quiet_logs"] = False
        row = run_one(t, stop=flag)     # a signal stops the run in flight: KeyboardInterrupt, no row
        record(task, row)
        _tick(bar, row)


def _run_pool(tasks, n_workers: int, record, bar, flag) -> None:
    """Process pool (spawn). A worker that dies (e.g. a crash inside an FMU) breaks the pool
    and every run in it: those runs are suspects, each run again alone in a one-worker pool,
    so only the run that kills its worker when alone is recorded as failed (a run that merely
    shared a broken pool is never blamed)."""
    import multiprocessing
    import shutil
    import tempfile

    ctx = multiprocessing.get_context("spawn")
    scratch = tempfile.mkdtemp(prefix="armcosim-sweep-workers-")     # the workers' TMPDIR, removed here
    try:
        with _spawnable_main():
            _pool_batches(ctx, tasks, n_workers, record, bar, flag, scratch)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _pool_batches(ctx, tasks, n_workers: int, record, bar, flag, scratch: str) -> None:
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    pending = list(tasks)
    suspect: set[str] = set()
    while pending:
        alone = next((t for t in pending if t["key"] in suspect), None)
        batch = [alone] if alone is not None else pending
        pending = [t for t in pending if t is not alone] if alone is not None else []
        pool = ProcessPoolExecutor(max_workers=min(n_workers, len(batch)), mp_context=ctx,
                                   initializer=_pool_worker_init, initargs=(scratch,))
        try:
            futs = {pool.submit(run_one, _task_for_worker(t)): t for t in batch}
            remaining = set(futs)
            while remaining:
                finished, remaining = wait(remaining, timeout=0.2, return_when=FIRST_COMPLETED)
                if flag[0]:
                    raise KeyboardInterrupt
                for f in finished:
                    task = futs[f]
                    try:
                        row = f.result()
                    except BrokenProcessPool:
                        if alone is None:
                            suspect.add(task["key"])
                            pending.append(task)
                            continue
                        row = _failed_row(task, "the worker process died while running this run alone "
                                                "(a crash inside an FMU?)")
                    except Exception as e:  # noqa: BLE001 - e.g. an unpicklable result
                        row = _failed_row(task, f"{type(e).__name__}: {e}")
                    record(task, row)
                    _tick(bar, row)
        except BaseException:
            _kill_pool(pool)
            raise
        pool.shutdown(wait=True)


def _kill_pool(pool) -> None:
    """Stop a pool now: cancel what is queued, end the workers (their runs in flight are not recorded)."""
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.kill()
        except Exception:  # noqa: BLE001 - already gone
            pass
    for p in procs:
        p.join(5)


def _local_cluster(LocalCluster, n: int, *, scratch=None):
    """A LocalCluster that only this process can use: every port (scheduler, workers, their HTTP
    servers) bound to 127.0.0.1, the dashboard off, and TLS with temporary credentials made
    for this cluster (``security=True``), so another local process cannot attach a client;
    the workers' scratch folder a new private one.
    """
    try:
        import cryptography  # noqa: F401 - distributed makes the temporary certificates with it
    except ImportError as e:  # pragma: no cover - a dependency of the sweep extra
        raise SweepSpecError([f"dask: a local cluster needs 'cryptography' for its TLS credentials ({e})"]) from None
    from ..archive import make_extraction_dir
    # the workers' scratch space (dask-scratch-space, its lock files) in a new private folder
    # (0700, removed with the cluster or at exit): not $TMPDIR/dask-scratch-space, which
    # another user can make first and fill with symlinks (issue 26)
    if scratch is None:
        scratch = make_extraction_dir("armcosim-dask-")
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                        local_directory=str(scratch),
                        dashboard_address="127.0.0.1:0",
                        scheduler_kwargs={"dashboard": False, "local_directory": str(scratch)},
                        worker_dashboard_address="127.0.0.1:0", security=True, silence_logs=logging.ERROR)


def _run_dask(tasks, dask, record, bar, flag) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise SweepSpecError([f"dask needs the 'sweep' extra: pip install 'armcosim[sweep]' ({e})"]) from None
    cluster = client = scratch = None
    own = False
    if isinstance(dask, bool) or not (isinstance(dask, (int, str)) or isinstance(dask, Client)):
        raise SweepSpecError([f"dask: expected a number of local workers, a scheduler address or a Client, "
                              f"got {dask!r}"])
    quiet = [logging.getLogger(n) for n in ("distributed", "tornado", "bokeh")]
    levels = [lg.level for lg in quiet]
    if isinstance(dask, int):
        if dask < 1:
            raise SweepSpecError([f"dask: expected at least 1 local worker, got {dask}"])
        for lg in quiet:                    # the scheduler runs in this process: keep its INFO lines quiet
            lg.setLevel(logging.WARNING)
        from ..archive import make_extraction_dir
        scratch = make_extraction_dir("armcosim-dask-")
        cluster = _local_cluster(LocalCluster, dask, scratch=scratch)
        client, own = Client(cluster, security=cluster.security), True
    elif isinstance(dask, str):
        client, own = Client(dask), True
    else:
        client = dask
    tag = uuid.uuid4().hex[:8]
    try:
        futs = {}
        for t in tasks:
            f = client.submit(run_one, _task_for_worker(t), key=f"armcosim-run-{t['key']}-{tag}", pure=False)
            futs[f.key] = (f, t)
        for f in as_completed([f for f, _ in futs.values()]):
            task = futs[f.key][1]
            try:
                row = f.result()
            except Exception as e:  # noqa: BLE001 - KilledWorker (the run crashed its worker) etc.
                row = _failed_row(task, f"dask: {type(e).__name__}: {e}")
            record(task, row)
            _tick(bar, row)
            f.release()
            if flag[0]:
                raise KeyboardInterrupt
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()
        if scratch is not None:
            from ..archive import remove_extraction_dir
            remove_extraction_dir(scratch)
        for lg, level in zip(quiet, levels):
            lg.setLevel(level)
