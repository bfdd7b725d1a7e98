"""Parameter sweeps: grid and random designs over a scenario, run on a process pool or dask.

``armcosim sweep SCENARIO --vary controller.gamma0[2]=150:200:10 --vary plant.m_b=normal(2,0.1)x64
--out DIR`` runs the scenario once per design point and writes one row per run to
``DIR/sweep.csv``.

Design
------
Each ``--vary NAME=SPEC`` (``NAME`` is ``instance.variable`` as in ``--set``) is either

a grid
    ``a:b:step`` (inclusive: ``a, a+step, ...`` up to ``b``, the k-th value computed as
    ``a + k*step``; integers if ``a``, ``b`` and ``step`` are all written as integers),
    ``[v1, v2, ...]`` (a TOML list: numbers, booleans) or a single value;
or a random draw
    ``normal(mu,sigma)xN`` or ``uniform(a,b)xN``: N values drawn with numpy's PCG64 from
    the seed sequence ``(seed, crc32(NAME))``, so a variable's draws depend only on the seed
    and its own name (adding another ``--vary`` does not change them).

The design is the **full factorial of the grids** (in the order given, the first one
varying slowest) **times the N random draws**: every random variable must have the same N,
and draw i of all random variables together forms one random sample; every grid point is
run with the same N samples (common random numbers). With grids only there are
``prod(len(grid))`` runs; with random variables only, N runs.

Runs, resume, failures
----------------------
Every run is identified by a key: the first 16 hex digits of the SHA-256 of the scenario
file's SHA-256, the varied values and the fixed overrides (``--set``, ``--stop``,
``--step``, ``--algorithm``). A run whose key already has a row in ``DIR/sweep.csv`` is
skipped, so rerunning the same command only runs what is missing (``--retry-failed`` also
reruns the failed ones). A run that fails (invalid value, FMU error, non-finite value,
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
reached), one column per varied variable, then the summary of
:func:`armcosim.papers.fotouhi1999.metrics.fotouhi_summary` when the scenario has an AdaptiveComputedTorque
controller: ``final:<c>.p_hat[k]`` (and e_x, e_Phi, resets), ``settle5:`` / ``settle2:``
(5 % / 2 % settling times of each estimated slot against the plant's true value, s, nan
if not settled; one column per interval between payload events), ``max_abs_e_after_1s:``
(nan for runs shorter than 1 s), ``max_abs_e:``, ``max_abs_de:``, ``peak_abs_tau:``,
``max_tip_error_m`` (tip to desired point), ``max_path_deviation_m`` (tip to the ellipse) and ``resets``; for other scenarios the final values of the
scenario's ``[metadata].summary`` variables.
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import inspect
import itertools
import json
import logging
import math
import os
import re
import sys
import time
import uuid
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ArmCosimError
from .journal import Journal
from ..outputs import atomic_write, prepare_output_dir

__all__ = ["Grid", "RandomDraw", "SweepResult", "SweepSpecError", "design", "parse_vary", "run_key",
           "run_one", "sweep", "add_parser", "run"]

log = logging.getLogger("armcosim.sweep")

#: Columns every row has, in this order, before the varied variables.
BASE_COLUMNS = ("run", "key", "status", "message", "wall_s", "t_end")
_TEXT_COLUMNS = ("key", "status", "message")
#: Estimated-parameter slots of the controller (tlrm.LINEAR_PARAMETERS) -> plant parameter.
_SLOT_TO_PLANT = ("m_a", "m_b", "m1", "m2", "I1", "I2", "fv[1]", "fv[2]", "fc[1]", "fc[2]")
_CONTROLLERS = ("AdaptiveComputedTorque", "AdaptiveComputedTorqueC")
_PLANTS = ("TwoLinkArm", "TwoLinkArmC")
_TRAJECTORIES = ("EllipseTrajectory", "EllipseTrajectoryC")
#: Rewrite sweep.csv at most this often while runs complete (s); always at the end.
_WRITE_EVERY_S = 2.0
_MAX_MESSAGE = 2000
#: The journal of finished runs (the source of truth; sweep.csv is derived from it).
JOURNAL_NAME = "sweep.journal"
#: What ``overwrite`` removes (only these; per-run folders under runs/ are replaced run by run).
SWEEP_FILES = (JOURNAL_NAME, "sweep.csv", "sweep.json")


class SweepSpecError(ArmCosimError, ValueError):
    """A ``--vary`` specification (or a sweep option) is invalid; nothing was run.

    ``problems`` lists every problem found, each naming the option and what was expected.
    """

    def __init__(self, problems: Sequence[str]):
        self.problems = list(problems)
        n = len(self.problems)
        super().__init__(f"{n} problem{'s' if n != 1 else ''} in the sweep specification:\n"
                         + "\n".join(f"  - {p}" for p in self.problems))


# --------------------------------------------------------------------------- design


@dataclass(frozen=True)
class Grid:
    """Values of one variable, every one of which is run (a factor of the full factorial)."""

    name: str
    values: tuple

    def __len__(self) -> int:
        return len(self.values)


@dataclass(frozen=True)
class RandomDraw:
    """``n`` values of one variable drawn from ``dist`` (``"normal"``: mean ``a``, standard
    deviation ``b``; ``"uniform"``: on ``[a, b)``)."""

    name: str
    dist: str
    a: float
    b: float
    n: int

    def draw(self, seed: int) -> tuple[float, ...]:
        """The n values for ``seed`` (PCG64 seeded with ``(seed, crc32(name))``)."""
        import numpy as np

        rng = np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(self.name.encode())]))
        x = rng.normal(self.a, self.b, self.n) if self.dist == "normal" else rng.uniform(self.a, self.b, self.n)
        return tuple(float(v) for v in x)


_NAME = re.compile(r"^[A-Za-z_][\w]*\.[A-Za-z_][\w.]*(\[\d+\])?$")
_GRID = re.compile(r"^([^:\[\]]+):([^:\[\]]+):([^:\[\]]+)$")
_RANDOM = re.compile(r"^(normal|uniform)\(([^,()]+),([^,()]+)\)\s*[xX]\s*(\d+)$")
_INT = re.compile(r"^[+-]?\d+$")


def _number(text: str, what: str, problems: list[str]):
    t = text.strip()
    if _INT.match(t):
        return int(t)
    try:
        v = float(t)
    except ValueError:
        problems.append(f"{what}: expected a number, got {t!r}")
        return None
    if not math.isfinite(v):
        problems.append(f"{what}: expected a finite number, got {t!r}")
        return None
    return v


def _clean(v: float) -> float:
    """``a + k*step`` rounded to 12 significant digits (0.1*3 -> 0.3, not 0.30000000000000004)."""
    return float(f"{v:.12g}")


def _parse_spec(name: str, spec: Any, problems: list[str]) -> Grid | RandomDraw | None:
    where = f"--vary {name}"
    if not isinstance(spec, str):                       # Python API: a sequence of values
        try:
            values = tuple(spec)
        except TypeError:
            problems.append(f"{where}: expected a spec string or a sequence of values, got {type(spec).__name__}")
            return None
        if not values:
            problems.append(f"{where}: expected at least one value, got an empty sequence")
            return None
        return Grid(name, values)
    text = spec.strip()
    m = _RANDOM.match(text.replace(" ", ""))
    if m:
        dist = m.group(1)
        a = _number(m.group(2), f"{where}: {dist} first parameter", problems)
        b = _number(m.group(3), f"{where}: {dist} second parameter", problems)
        n = int(m.group(4))
        if n < 1:
            problems.append(f"{where}: expected at least 1 draw (xN with N >= 1), got x{n}")
        if a is None or b is None:
            return None
        if dist == "normal" and not b >= 0:
            problems.append(f"{where}: normal(mu, sigma) needs sigma >= 0, got sigma = {b}")
        if dist == "uniform" and not a <= b:
            problems.append(f"{where}: uniform(a, b) needs a <= b, got a = {a}, b = {b}")
        return RandomDraw(name, dist, float(a), float(b), n)
    if re.match(r"^(normal|uniform)\b", text) or re.match(r"^\w+\(", text):
        problems.append(f"{where}: expected normal(mu,sigma)xN or uniform(a,b)xN (e.g. normal(2,0.1)x64), "
                        f"got {text!r}")
        return None
    m = _GRID.match(text.replace(" ", ""))
    if m:
        a, b, s = (_number(g, f"{where}: grid a:b:step", problems) for g in m.groups())
        if a is None or b is None or s is None:
            return None
        if s == 0 or (b - a) * s < 0:
            problems.append(f"{where}: grid a:b:step needs a step of the sign of b - a (and not 0), "
                            f"got {a}:{b}:{s}")
            return None
        n = int(math.floor((b - a) / s + 1e-9)) + 1
        if n > 1_000_000:
            problems.append(f"{where}: grid {a}:{b}:{s} has {n} points; expected at most 1e6")
            return None
        if all(isinstance(x, int) for x in (a, b, s)):
            return Grid(name, tuple(a + k * s for k in range(n)))
        return Grid(name, tuple(_clean(a + k * s) for k in range(n)))
    from ..scenario import parse_override_value

    value = parse_override_value(text)
    values = tuple(value) if isinstance(value, list) else (value,)
    if not values:
        problems.append(f"{where}: expected at least one value, got an empty list")
        return None
    bad = [v for v in values if not isinstance(v, (bool, int, float))]
    if bad:
        problems.append(f"{where}: expected a:b:step, [v1, v2, ...] of numbers/booleans, normal(mu,sigma)xN "
                        f"or uniform(a,b)xN, got {text!r}")
        return None
    return Grid(name, values)


def parse_vary(text: str) -> tuple[str, str]:
    """Split ``NAME=SPEC`` (the CLI form) into ``(name, spec)``.

    Raises
    ------
    SweepSpecError
        If there is no ``=`` or the name is not ``instance.variable``.
    """
    if "=" not in text:
        raise SweepSpecError([f"--vary {text!r}: expected NAME=SPEC, e.g. --vary plant.m_b=normal(2,0.1)x64"])
    name, spec = text.split("=", 1)
    name = name.strip()
    if not _NAME.match(name):
        raise SweepSpecError([f"--vary {text!r}: expected NAME as instance.variable (e.g. controller.gamma0[2]), "
                              f"got {name!r}"])
    return name, spec


def design(vary: Mapping[str, Any], *, seed: int = 0) -> list[dict[str, Any]]:
    """The design points: full factorial of the grids times the random draws.

    Parameters
    ----------
    vary : mapping of str to spec
        ``{"controller.gamma0[2]": "150:200:10", "plant.m_b": "normal(2,0.1)x64"}``; a spec is
        a string as on the command line or a sequence of values (a grid).
    seed : int
        Seed of the random draws.

    Returns
    -------
    list of dict
        One ``{name: value}`` per run, grids in the given order (the first varies
        slowest), the random sample index fastest.

    Raises
    ------
    SweepSpecError
        With every problem found.
    """
    problems: list[str] = []
    if not vary:
        problems.append("nothing to vary: give at least one --vary NAME=SPEC")
    factors = []
    for name, spec in vary.items():
        if not _NAME.match(name):
            problems.append(f"--vary {name}: expected NAME as instance.variable (e.g. plant.m_b)")
            continue
        f = _parse_spec(name, spec, problems)
        if f is not None:
            factors.append(f)
    grids = [f for f in factors if isinstance(f, Grid)]
    randoms = [f for f in factors if isinstance(f, RandomDraw)]
    sizes = {r.n for r in randoms}
    if len(sizes) > 1:
        problems.append("random variables are drawn together (draw i of each forms sample i), so they need the "
                        "same N; got " + ", ".join(f"{r.name} x{r.n}" for r in randoms))
    if problems:
        raise SweepSpecError(problems)
    n_random = randoms[0].n if randoms else 1
    draws = {r.name: r.draw(seed) for r in randoms}
    points = []
    for combo in itertools.product(*(g.values for g in grids)):
        base = dict(zip((g.name for g in grids), combo))
        for i in range(n_random):
            p = dict(base)
            for r in randoms:
                p[r.name] = draws[r.name][i]
            points.append(p)
    return points


def run_key(scenario_sha256: str, values: Mapping[str, Any], fixed: Mapping[str, Any]) -> str:
    """Identity of a run: 16 hex digits of SHA-256 over the scenario hash, varied values and
    fixed overrides (JSON, sorted keys; floats by their shortest exact repr)."""
    doc = {"scenario": scenario_sha256, "vary": {k: values[k] for k in sorted(values)},
           "fixed": {k: fixed[k] for k in sorted(fixed)}}
    text = json.dumps(doc, sort_keys=True, allow_nan=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


# --------------------------------------------------------------------------- one run (worker side)


def _start_value(info, name: str):
    for var, value, _origin in info.start_values:
        if var.name == name:
            return value
    v = info.variables.get(name)
    if v is None or v.start is None:
        return None
    if v.type == "Boolean":
        return str(v.start).lower() in ("true", "1")
    try:
        return float(v.start)
    except ValueError:
        return None


def _role(system, models: Sequence[str]):
    for info in system.components:
        if info.model_name in models:
            return info
    return None


def summarize(result, system) -> dict[str, Any]:
    """Summary metrics of one run (the metric columns of ``sweep.csv``).

    Parameters
    ----------
    result : SimulationResult
    system : System
        The resolved system of the run (for the true parameter values and events).
    """
    from ..papers.fotouhi1999.metrics import fotouhi_summary

    data = result.data
    names = set(data.dtype.names)
    out: dict[str, Any] = {}
    ctrl, plant, traj = _role(system, _CONTROLLERS), _role(system, _PLANTS), _role(system, _TRAJECTORIES)
    if ctrl is None or len(data) == 0:
        meta = system.scenario.metadata or {}
        for ref in meta.get("summary", ()) if isinstance(meta, Mapping) else ():
            for col in [c for c in data.dtype.names if c == ref or c.startswith(ref + "[")]:
                out[f"final:{col}"] = float(data[col][-1]) if len(data) else math.nan
        return out
    c = ctrl.name
    est = [k for k in range(1, len(_SLOT_TO_PLANT) + 1) if _start_value(ctrl, f"estimate[{k}]")]
    truth = {}
    if plant is not None:
        t0 = float(data["time"][0])
        for k in est:
            pname = _SLOT_TO_PLANT[k - 1]
            v0 = _start_value(plant, pname)
            if v0 is None:
                continue
            changes = [(float(ev.time), float(value)) for ev in system.events
                       for comp, var, value in ev.settings if comp == plant.name and var.name == pname]
            truth[f"p_hat[{k}]"] = sorted([(t0, float(v0))] + changes)
    t = data["time"]
    after = 1.0
    short = float(t[-1]) < after - 1e-12
    ellipse = None
    if traj is not None and plant is not None:
        geo = {k: _start_value(traj, k) for k in ("y0", "z0", "a", "b", "theta")}
        if all(isinstance(v, float) for v in geo.values()):
            ellipse = geo
    kw = {"ellipse": ellipse} if ellipse is not None and "ellipse" in inspect.signature(fotouhi_summary).parameters else {}
    s = fotouhi_summary(data, controller=c, plant=plant.name if plant else "plant",
                        trajectory=traj.name if traj else "trajectory", truth=truth,
                        after=float(t[0]) if short else after, **kw)
    for k in est:
        out[f"final:{c}.p_hat[{k}]"] = float(data[f"{c}.p_hat[{k}]"][-1])
    for v in ("e_x", "e_Phi"):
        if f"{c}.{v}" in names:
            out[f"final:{c}.{v}"] = float(data[f"{c}.{v}"][-1])
    for kind, label in (("settling_5pct", "settle5"), ("settling_2pct", "settle2")):
        for slot, values in s[kind].items():
            if len(values) == 1:
                out[f"{label}:{c}.{slot}"] = values[0]
            else:
                for i, v in enumerate(values, start=1):
                    out[f"{label}:{c}.{slot}#{i}"] = v
    for j in (1, 2):
        out[f"max_abs_e_after_1s:{c}.e[{j}]"] = math.nan if short else s["max_abs_e_after_1s"][j - 1]
    for j in (1, 2):
        out[f"max_abs_e:{c}.e[{j}]"] = s["max_abs_e"][j - 1]
    for j in (1, 2):
        out[f"max_abs_de:{c}.de[{j}]"] = s["max_abs_de"][j - 1]
    for j in (1, 2):
        out[f"peak_abs_tau:{c}.tau[{j}]"] = s["peak_abs_tau"][j - 1]
    for k in ("max_tip_error_m", "max_path_deviation_m", "max_tip_deviation_m"):
        if k in s:
            out[k] = s[k]
    if "resets" in s:
        out["resets"] = s["resets"]
    return out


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
        system = check_scenario(task["scenario"], stop=task.get("stop"), step=task.get("step"),
                                algorithm=task.get("algorithm"), set=dict(task["set"]),
                                fmu_path=task.get("fmu_path"))
        with Execution(system, progress=False, stop=stop) as ex:
            result = ex.run()
    except StepError as e:
        row["status"], row["message"] = "failed", _one_line(e)
        result = getattr(e, "result", None)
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


def _pool_worker_init() -> None:
    """Pool workers: quiet logs; SIGINT/SIGTERM are the parent's to handle (it kills the workers); a worker
    whose parent dies (even by SIGKILL) is killed by the kernel (Linux ``PR_SET_PDEATHSIG``)."""
    import signal

    logging.getLogger("armcosim").setLevel(logging.CRITICAL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # a terminal's Ctrl-C reaches the whole group
    signal.signal(signal.SIGTERM, signal.SIG_IGN)    # so does `kill -TERM -PGID`: the parent decides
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


# --------------------------------------------------------------------------- the table


@dataclass
class SweepResult:
    """The results table of a sweep (``DIR/sweep.csv``), one row per run, sorted by run.

    Attributes
    ----------
    rows : list of dict
        Column name -> value (floats for numbers, ``nan`` where a run has no value).
    columns : list of str
    path : pathlib.Path or None
        The CSV file (None without ``out``).
    ran, skipped, failed : int
        Runs executed now, runs skipped because ``sweep.csv`` had them, failed rows in the table.
    wall_s : float
        Wall time of this call (s).
    """

    rows: list[dict[str, Any]]
    columns: list[str]
    path: Path | None = None
    ran: int = 0
    skipped: int = 0
    failed: int = 0
    wall_s: float = 0.0
    design_size: int = 0
    notes: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.rows)

    def column(self, name: str):
        """One column as a numpy array (float, or object for the text columns)."""
        import numpy as np

        if name not in self.columns:
            raise KeyError(f"no column {name!r} in the sweep table; columns: {', '.join(self.columns)}")
        vals = [r.get(name, math.nan) for r in self.rows]
        if name in _TEXT_COLUMNS:
            return np.array(vals, dtype=object)
        return np.array([math.nan if v is None or v == "" else v for v in vals], dtype=float)


def _columns(rows: Sequence[Mapping[str, Any]], varied: Sequence[str]) -> list[str]:
    cols = list(BASE_COLUMNS) + [v for v in varied if v not in BASE_COLUMNS]
    seen = set(cols)
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    return cols


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _parse_cell(col: str, text: str) -> Any:
    if col in _TEXT_COLUMNS:
        return text
    if text == "":
        return math.nan
    if text in ("true", "false"):
        return text == "true"
    if col == "run" or _INT.match(text):
        try:
            return int(text)
        except ValueError:
            pass
    try:
        return float(text)
    except ValueError:
        return text


def _read_table(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return [{k: _parse_cell(k, v if v is not None else "") for k, v in r.items() if k is not None}
                for r in csv.DictReader(f)]


def _write_table(path: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> None:
    import io

    f = io.StringIO(newline="")
    w = csv.writer(f)
    w.writerow(columns)
    for r in rows:
        w.writerow([_fmt(r.get(c)) for c in columns])
    atomic_write(path, f.getvalue())


def _sort(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return sorted(rows, key=lambda r: (r.get("run") if isinstance(r.get("run"), int) else 1 << 62, str(r.get("key"))))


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


def sweep(scenario: str | os.PathLike, vary: Mapping[str, Any], *, out: str | os.PathLike | None = None,
          seed: int = 0, workers: int | None = None, dask: Any = None, stop: float | None = None,
          step: float | None = None, algorithm: str | None = None, set: Mapping[str, Any] | None = None,
          fmu_path: Sequence[str | os.PathLike] | None = None, per_run_csv: bool = False,
          retry_failed: bool = False, progress: bool | None = None, overwrite: bool = False) -> SweepResult:
    """Run a scenario over a design; return (and write to ``out/sweep.csv``) the results table.

    Parameters
    ----------
    scenario : path-like
        The scenario TOML file.
    vary : mapping of str to spec
        ``{"controller.gamma0[2]": "150:200:10", "plant.m_b": "normal(2,0.1)x64"}`` (see the
        module docstring for the specs and how they combine) or sequences of values (grids).
    out : path-like, optional
        Folder of ``sweep.csv`` (and ``sweep.json``, ``runs/``); needed to resume.
    seed : int
        Seed of the random draws (default 0: the same command draws the same values).
    workers : int, optional
        Size of the process pool (default: ``os.cpu_count()``); 0 runs in this process.
    dask : int, str or distributed.Client, optional
        Run on dask instead: an int is a ``LocalCluster`` of that many single-threaded
        worker processes (closed at the end), a str a scheduler address, a ``Client`` is
        used as is. Exclusive with ``workers``.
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
    from ..master import check_scenario
    from ..signals import deferred_signals

    w0 = time.perf_counter()
    problems = []
    if workers is not None and dask is not None:
        problems.append("give either workers (a process pool) or dask, not both")
    if workers is not None and (not isinstance(workers, int) or workers < 0):
        problems.append(f"workers: expected an integer >= 0, got {workers!r}")
    if per_run_csv and out is None:
        problems.append("per_run_csv needs out (the folder to write the runs into)")
    fixed_set = dict(set or {})
    clash = [k for k in vary if k in fixed_set]
    if clash:
        problems.append(f"{', '.join(clash)}: both varied and fixed by set; drop one")
    if problems:
        raise SweepSpecError(problems)
    points = design(vary, seed=seed)
    scenario_path = Path(scenario).resolve()
    search = _fmu_search_path(fmu_path)
    base = check_scenario(scenario_path, stop=stop, step=step, algorithm=algorithm, set=fixed_set or None,
                          fmu_path=search)
    name_problems = _check_names(base, list(vary))
    if name_problems:
        raise SweepSpecError(name_problems)
    fixed = {"set": fixed_set, "stop": stop, "step": step, "algorithm": algorithm}
    sha = base.scenario.sha256
    out_dir = Path(out) if out is not None else None
    table_path = out_dir / "sweep.csv" if out_dir is not None else None
    lock = journal = None
    with deferred_signals() as flag:      # from here on a signal stops the sweep cleanly
        if out_dir is not None:
            lock, journal = _open_folder(out_dir, table_path, overwrite)
        try:
            return _sweep_locked(points, scenario_path, search, sha, fixed, fixed_set, vary, seed, workers, dask,
                                 stop, step, algorithm, per_run_csv, retry_failed, progress, out_dir, table_path,
                                 journal, w0, flag)
        finally:
            if journal is not None:
                journal.close()
            if lock is not None:
                lock.release()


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
            for r in _read_table(table_path):
                if r.get("key"):
                    journal.append(r["key"], r)
    except BaseException:
        if journal is not None:
            journal.close()
        lock.release()
        raise
    return lock, journal


def _sweep_locked(points, scenario_path, search, sha, fixed, fixed_set, vary, seed, workers, dask, stop, step,
                  algorithm, per_run_csv, retry_failed, progress, out_dir, table_path, journal, w0, flag):
    from ..signals import Interrupted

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
        if prev is not None and not (retry_failed and prev.get("status") != "ok"):
            skipped += 1
            continue
        tasks.append({"index": i, "key": key, "scenario": str(scenario_path), "set": {**fixed_set, **p},
                      "stop": stop, "step": step, "algorithm": algorithm, "fmu_path": search,
                      "per_run_dir": str(out_dir / "runs" / f"{i:05d}-{key}") if per_run_csv else None,
                      "quiet_logs": True, "_values": p})
    rows = {r["key"]: r for r in existing if r.get("key")}
    varied = list(vary)
    if out_dir is not None:
        atomic_write(out_dir / "sweep.json", json.dumps({
            "scenario": str(scenario_path), "scenario_sha256": sha, "vary": {k: (v if isinstance(v, str) else list(v))
                                                                            for k, v in vary.items()},
            "seed": seed, "fixed": fixed, "design_size": len(points), "combination":
                "full factorial of the grids x the random draws (draw i of every random variable is sample i)",
            "backend": _backend_name(workers, dask), "argv": sys.argv}, indent=2, default=str) + "\n")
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
        ordered = _sort(list(rows.values()))
        _write_table(table_path, ordered, _columns(ordered, varied))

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
    ordered = _sort(list(rows.values()))
    return SweepResult(rows=ordered, columns=_columns(ordered, varied), path=table_path, ran=ran[0],
                       skipped=skipped, failed=sum(1 for r in ordered if r.get("status") != "ok"),
                       wall_s=time.perf_counter() - w0, design_size=len(points), notes=notes)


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
    """Process pool (spawn). A worker that dies (e.g. a crash inside an FMU) breaks the pool:
    the runs in flight are resubmitted to a new pool, and a run that was in flight in two
    broken pools is recorded as failed."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    pending = list(tasks)
    broken_in = {t["key"]: 0 for t in tasks}
    while pending:
        pool = ProcessPoolExecutor(max_workers=min(n_workers, len(pending)), mp_context=ctx,
                                   initializer=_pool_worker_init)
        try:
            futs = {pool.submit(run_one, _task_for_worker(t)): t for t in pending}
            pending = []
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
                        broken_in[task["key"]] += 1
                        if broken_in[task["key"]] >= 2:
                            row = _failed_row(task, "the worker process died while running this run "
                                                    "(twice; a crash inside an FMU?)")
                        else:
                            pending.append(task)
                            continue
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


def _local_cluster(LocalCluster, n: int):
    """A LocalCluster that only this process can use: every port (scheduler, workers, their HTTP
    servers) bound to 127.0.0.1, the dashboard off, and TLS with temporary credentials made
    for this cluster (``security=True``), so another local process cannot attach a client.
    """
    try:
        import cryptography  # noqa: F401 - distributed makes the temporary certificates with it
    except ImportError as e:  # pragma: no cover - a dependency of the sweep extra
        raise SweepSpecError([f"dask: a local cluster needs 'cryptography' for its TLS credentials ({e})"]) from None
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
                        worker_dashboard_address="127.0.0.1:0", security=True, silence_logs=logging.ERROR)


def _run_dask(tasks, dask, record, bar, flag) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise SweepSpecError([f"dask needs the 'sweep' extra: pip install 'armcosim[sweep]' ({e})"]) from None
    cluster = client = None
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
        cluster = _local_cluster(LocalCluster, dask)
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
        for lg, level in zip(quiet, levels):
            lg.setLevel(level)


# --------------------------------------------------------------------------- CLI


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``sweep`` on the ``armcosim`` subparsers."""
    from ..cli.options import add_override_arguments

    p = subparsers.add_parser(
        "sweep", help="run a scenario over a grid / random design, on a process pool or dask",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run SCENARIO once per design point; one row per run in DIR/sweep.csv.\n\n"
                    "Design: every --vary NAME=SPEC is a grid (a:b:step inclusive, [v1,v2,...], or one value)\n"
                    "or a random draw (normal(mu,sigma)xN, uniform(a,b)xN; seeded by --seed and the name).\n"
                    "Runs = full factorial of the grids (first --vary slowest) x the N random samples:\n"
                    "all random variables need the same N, draw i of each forms sample i, and every grid\n"
                    "point uses the same N samples. E.g. --vary controller.gamma0[2]=150:200:10\n"
                    "--vary plant.m_b=normal(2,0.1)x64 gives 6 x 64 = 384 runs.\n\n"
                    "Resume: a run whose key (hash of the scenario file, the varied values and the fixed\n"
                    "overrides) is in DIR/sweep.csv is skipped. A failing run is recorded with its message;\n"
                    "the others go on. Exit code 0 if every run in the table is ok, 1 if any failed,\n"
                    "2 for an invalid specification.")
    p.add_argument("scenario", help="scenario .toml file")
    p.add_argument("--vary", action="append", required=True, metavar="NAME=SPEC",
                   help="variable to vary: a:b:step | [v1,v2,...] | normal(mu,sigma)xN | uniform(a,b)xN (repeatable)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random draws (default 0)")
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
    p.add_argument("--dry-run", action="store_true", help="print the design and exit")
    p.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    add_override_arguments(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """``armcosim sweep``: returns 0 (all ok), 1 (some run failed), 2 (invalid specification)."""
    from ..cli.options import overrides

    vary: dict[str, str] = {}
    problems = []
    for text in args.vary:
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
        points = design(vary, seed=args.seed)
        print(f"{len(points)} runs; first {min(len(points), 5)}:")
        for p in points[:5]:
            print("  " + ", ".join(f"{k} = {v!r}" for k, v in p.items()))
        return 0
    dask = args.dask_local if args.dask_local is not None else args.scheduler
    res = sweep(args.scenario, vary, out=args.out, seed=args.seed, workers=args.workers, dask=dask,
                per_run_csv=args.per_run_csv, retry_failed=args.retry_failed, overwrite=args.overwrite,
                progress=False if args.no_progress else None, **kw)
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
