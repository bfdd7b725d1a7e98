"""Scenario files: load and validate TOML into frozen, FMI-free dataclasses.

A scenario names the components (FMUs and their parameters), the connections
between them, the experiment (time grid and algorithm), timed events and what
to record.  The format is documented in ``docs/scenario-format.md``.

:func:`load_scenario` reads the file with the standard library's :mod:`tomllib`,
checks everything that can be checked without opening an FMU (key names, value
types, the time grid, event times, FMU files exist) and returns a frozen
:class:`Scenario`.  All problems are collected and raised together as one
:class:`~armcosim.errors.ScenarioError`.  Checks against the FMUs'
modelDescriptions happen later, in :func:`armcosim.master.resolve`.
"""
from __future__ import annotations

import copy
import difflib
import hashlib
import logging
import math
import os
import re
import threading
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..errors import ScenarioError
from .model import (ALGORITHMS, GRID_RTOL, Component, Connection, Event, Experiment, Output, Scenario,
                    Setting, Value)
from .search import find_fmu, fmu_search_path

_log = logging.getLogger(__name__)

__all__ = ["integer_ratio", "load_scenario", "parse_override_value", "suggest"]

#: ``sweep`` is the default design of ``armcosim sweep``, checked there (armcosim.sweep.runner.file_design).
_TOP_KEYS = ("description", "metadata", "experiment", "components", "connections", "events", "output", "sweep")
_EXPERIMENT_KEYS = ("start", "stop", "step", "algorithm", "order", "loop_tolerance", "loop_max_iterations",
                   "step_min", "step_max", "rtol", "atol", "extrapolation")
_COMPONENT_KEYS = ("fmu", "parameters", "step_multiple", "interface", "solver", "inputs")
_INPUTS_KEYS = ("file", "interpolation")
_INTERFACES = ("co-simulation", "model-exchange")
_SOLVER_KEYS = ("method", "rtol", "atol", "max_step", "max_event_iterations", "max_events_per_step")
#: Integrators for model-exchange components (see armcosim.master.fmi.kinds).
SOLVER_METHODS = ("cvode", "scipy-RK45", "scipy-DOP853", "scipy-Radau", "scipy-BDF", "scipy-LSODA")
_CONNECTION_KEYS = ("from", "to")
_EVENT_KEYS = ("time", "set")
_OUTPUT_KEYS = ("variables", "output_interval")
#: ``[experiment].extrapolation`` of ``algorithm = "adaptive"`` (master/adaptive.py, master/richardson.py).
EXTRAPOLATIONS = ("none", "richardson")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")


# --------------------------------------------------------------------------- helpers


def suggest(name: str, candidates: Sequence[str], *, cutoff: float = 0.6) -> str:
    """``" (did you mean 'x'?)"`` for the nearest candidate, or ``""``."""
    match = difflib.get_close_matches(name, list(candidates), n=1, cutoff=cutoff)
    return f" (did you mean '{match[0]}'?)" if match else ""


#: TOML value types in messages, first match wins (bool before int: a bool is an int).
_TYPE_NAMES = ((bool, "a boolean"), (int, "an integer"), (float, "a float"), (str, "a string"),
               (list, "an array"), (dict, "a table"))


def _type_name(value: Any) -> str:
    return next((name for t, name in _TYPE_NAMES if isinstance(value, t)), type(value).__name__)


def _show(value: Any) -> str:
    """A value as the user wrote it, for 'got ...'."""
    if isinstance(value, dict):
        return "a table {" + ", ".join(value) + "}"
    return repr(value)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def integer_ratio(x: float, y: float, *, rtol: float = GRID_RTOL) -> int | None:
    """``round(x/y)`` if ``x/y`` is an integer within ``rtol``, else ``None``."""
    r = x / y
    n = round(r)
    if abs(r - n) <= rtol * max(1.0, abs(r)):
        return int(n)
    return None


def parse_override_value(text: str) -> Value | list[Value]:
    """Parse the value of ``--set comp.var=VALUE`` as a TOML value; bare words are strings.

    >>> parse_override_value("3.0"), parse_override_value("[1, 2]"), parse_override_value("abc")
    (3.0, [1, 2], 'abc')
    """
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


# --------------------------------------------------------------------------- loader


class Checker:
    """Collects problems, each prefixed with the file name."""

    def __init__(self, path: Path, lines: Mapping[str, int] | None = None):
        self.path = path
        self.lines = lines or {}                   # key -> line (scenario.lines.key_lines)
        self.problems: list[str] = []
        self.partial: "Scenario | None" = None     # what could be built despite the problems

    def add(self, where: str, what: str) -> None:
        from .lines import line_of
        line = line_of(self.lines, where)
        at = f"{self.path.name}: line {line}" if line else self.path.name
        self.problems.append(f"{at}: {where}: {what}" if where else f"{at}: {what}")

    def unknown_keys(self, table: Mapping[str, Any], allowed: Sequence[str], where: str,
                     required: Sequence[str] = ()) -> None:
        """Each key of ``table`` not in ``allowed`` is a problem; the suggestion prefers a
        ``required`` key that is missing (``stpe`` -> ``step`` when ``step`` is absent)."""
        missing = [k for k in required if k not in table]
        for key in table:
            if key not in allowed:
                hint = suggest(key, missing, cutoff=0.5) or suggest(key, allowed)
                self.add(f"{where}.{key}" if where else key,
                         f"unknown key{hint}; allowed keys: {', '.join(allowed)}")

    def tables(self, doc: Mapping[str, Any], key: str, allowed: Sequence[str], required: Sequence[str],
               *, label: Callable[[dict], str | None] | None = None) -> Iterator[tuple[str, dict]]:
        """``(where, table)`` for each table of the array of tables ``[[key]]`` of ``doc``: a
        value that is not an array, an item that is not a table, unknown keys are problems
        (``label(item)`` names an item in ``where`` besides its number)."""
        raw = doc.get(key, [])
        if not isinstance(raw, list):
            self.add(f"[[{key}]]", f"expected an array of tables ([[{key}]]), got {_type_name(raw)}")
            return
        for i, item in enumerate(raw, start=1):
            name = label(item) if label is not None else None
            where = f"[[{key}]] #{i} ({name})" if name else f"[[{key}]] #{i}"
            table = self.table(item, where)
            if table is None:
                continue
            self.unknown_keys(table, allowed, where, required=required)
            yield where, table

    def table(self, value: Any, where: str) -> dict | None:
        if not isinstance(value, dict):
            self.add(where, f"expected a table, got {_type_name(value)} {_show(value)}")
            return None
        return value

    def number(self, table: Mapping[str, Any], key: str, where: str, *, default: float | None = None,
               required: bool = False) -> float | None:
        if key not in table:
            if required:
                self.add(f"{where}.{key}", "missing (required): expected a number of seconds")
            return default
        v = table[key]
        if not _is_number(v) or not math.isfinite(v):
            self.add(f"{where}.{key}", f"expected a finite number, got {_type_name(v)} {_show(v)}")
            return None
        return float(v)


def _split_ref(ref: Any, where: str, chk: Checker, components: Sequence[str]) -> tuple[str, str] | None:
    """Check an ``"instance.variable"`` string and split it."""
    if not isinstance(ref, str):
        chk.add(where, f"expected a string \"instance.variable\", got {_type_name(ref)} {_show(ref)}")
        return None
    if "." not in ref or ref.startswith(".") or ref.endswith("."):
        chk.add(where, f"expected \"instance.variable\" (e.g. \"plant.phi[1]\"), got {ref!r}")
        return None
    comp, var = ref.split(".", 1)
    if comp not in components:
        chk.add(where, f"no component named '{comp}' in {ref!r}{suggest(comp, components)}; "
                       f"components: {', '.join(components) or '(none)'}")
        return None
    return comp, var


def _expand_value(component: str, variable: str, value: Any, origin: str, chk: Checker) -> list[Setting]:
    """Expand ``kp = [1, 2]`` into ``kp[1] = 1, kp[2] = 2``; check scalar types."""
    if isinstance(value, list):
        if not value:
            chk.add(origin, "expected a value or a non-empty array, got []")
            return []
        out = []
        for i, v in enumerate(value, start=1):
            if isinstance(v, (list, dict)):
                chk.add(f"{origin}[{i}]", f"expected a boolean, number or string, got {_type_name(v)} {_show(v)}")
                continue
            out.append(Setting(component, f"{variable}[{i}]", v, f"{origin}[{i}]", len(value)))
        return out
    if isinstance(value, dict):
        chk.add(origin, f"expected a boolean, number, string or array, got {_show(value)}; "
                        f"if the variable name contains a dot, quote it: \"{variable}.{next(iter(value), 'x')}\" = ...")
        return []
    if isinstance(value, float) and not math.isfinite(value):
        chk.add(origin, f"expected a finite number, got {value!r}")
        return []
    if not isinstance(value, (bool, int, float, str)):
        chk.add(origin, f"expected a boolean, number or string, got {_type_name(value)} {_show(value)}")
        return []
    return [Setting(component, variable, value, origin)]


def load_scenario(path: str | os.PathLike, *, stop: float | None = None, step: float | None = None,
                  algorithm: str | None = None, set: Mapping[str, Any] | None = None,
                  fmu_path: Sequence[str | os.PathLike] | None = None) -> Scenario:
    """Load and validate a scenario file (no FMU is opened).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.toml`` file, or an SSP 1.0 archive (``.ssp``) whose SSD is read with
        :func:`armcosim.scenario.ssp.scenario_document_from_ssp`.
    stop, step : float, optional
        Override ``[experiment].stop`` / ``.step`` (s).
    algorithm : {"jacobi", "gauss-seidel", "jacobi-sampled"}, optional
        Override ``[experiment].algorithm``.
    set : mapping of str to value, optional
        ``{"plant.m_b": 3.0, "controller.kp": [225, 225]}``: parameter overrides,
        applied after the file's ``parameters``.
    fmu_path : sequence of path-like, optional
        Extra folders searched for FMUs (after the scenario's folder, before
        ``$ARMCOSIM_FMU_PATH``).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        With every problem found, each naming the file, the key path and what was
        expected.
    """
    path = Path(path)
    chk = Checker(path)
    from ..safeio import FileRefused, read_regular
    try:      # a regular file only (no device, FIFO, folder); a TOML file at most ARMCOSIM_MAX_TEXT_BYTES
        raw_bytes = read_regular(path, "scenario file", max_bytes=0 if path.suffix.lower() == ".ssp" else None)
    except FileRefused as e:
        raise ScenarioError(str(path), [str(e).removeprefix(f"{path}: ")]) from None
    ssp_dir: Path | None = None
    if path.suffix.lower() == ".ssp":
        # an SSP 1.0 archive: its SSD becomes the same document a TOML file parses to, and
        # its FMUs are taken from the folder they were extracted to, only (a file beside the
        # .ssp never replaces one inside it); extracted once per process and content
        doc, ssp_dir = ssp_document(path, hashlib.sha256(raw_bytes).hexdigest())
        from .ssp import ssp_key_lines
        chk.lines = ssp_key_lines(path)          # "31 of SystemStructure.ssd": messages say "line 31 of ..."
    else:
        try:
            # utf-8-sig: a byte-order mark (Windows editors write one) is not a TOML statement
            doc = tomllib.loads(raw_bytes.decode("utf-8-sig"))
            from .lines import key_lines
            chk.lines = key_lines(raw_bytes.decode("utf-8-sig"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise ScenarioError(str(path), [f"{path.name}: not valid TOML: {e}"]) from None
    overrides: dict[str, Any] = {}
    for key, val in (("stop", stop), ("step", step), ("algorithm", algorithm)):
        if val is not None:
            overrides[key] = val
    if set:
        overrides["set"] = dict(set)
    if isinstance(fmu_path, (str, os.PathLike)):
        fmu_path = [fmu_path]          # one folder, not a sequence of characters
    if fmu_path:
        overrides["fmu_path"] = [str(p) for p in fmu_path]
        for p in fmu_path:
            if not Path(p).is_dir():
                chk.add("--fmu-path", f"{p}: {'is not a folder' if Path(p).exists() else 'no such folder'}; "
                                      "expected a folder to search for FMUs")
    scenario = build_scenario(doc, path=path, sha=hashlib.sha256(raw_bytes).hexdigest(), chk=chk,
                      stop=stop, step=step, algorithm=algorithm, set_=set,
                      fmu_path=list(fmu_path or []), ssp_dir=ssp_dir,
                      overrides=overrides, text=None if ssp_dir is not None else raw_bytes.decode("utf-8-sig"))
    if chk.problems:
        raise ScenarioError(str(path), chk.problems, partial=chk.partial,
                            note="(variables, causalities, units and values are checked against the FMUs' "
                                 "modelDescriptions once these are fixed)")
    assert scenario is not None
    if ssp_dir is not None:       # what a rerun needs to extract these very FMUs again (issue 26)
        import dataclasses
        members = {c.name: doc["components"][c.name]["fmu"] for c in scenario.components}
        scenario = dataclasses.replace(scenario, archive=MappingProxyType(
            {"path": str(path.resolve()), "sha256": scenario.sha256, "members": MappingProxyType(members)}))
    return scenario


_SSP_CACHE: dict[tuple[str, str], tuple[dict, Path]] = {}
_SSP_LOCK = threading.Lock()


def ssp_document(path: Path, sha: str) -> tuple[dict, Path]:
    """The scenario document of an SSP and its extraction folder, once per process and content."""
    from .ssp import scenario_document_from_ssp
    key = (str(path.resolve()), sha)
    with _SSP_LOCK:
        hit = _SSP_CACHE.get(key)
        if hit is None or not hit[1].is_dir():
            hit = _SSP_CACHE[key] = scenario_document_from_ssp(path)   # removed at exit and on SIGTERM
    return copy.deepcopy(hit[0]), hit[1]


def _input_table(name: str, raw, where: str, path: Path, ssp_dir, chk: "Checker"):
    """``[components.NAME].inputs = { file = "x_in.csv", interpolation = "linear" }`` (file relative to the scenario)."""
    from .signal_table import INTERPOLATIONS, InputTable

    if raw is None:
        return None
    at = f"{where}.inputs"
    if isinstance(raw, str):
        chk.add(at, f"expected a table, e.g. inputs = {{ file = {raw!r} }} (and interpolation = \"linear\" or "
                    "\"hold\"), got a string")
        return None
    raw = chk.table(raw, at)
    if raw is None:
        return None
    chk.unknown_keys(raw, _INPUTS_KEYS, at, required=("file",))
    file = raw.get("file")
    interp = raw.get("interpolation", "linear")
    ok = True
    if not isinstance(file, str) or not file:
        chk.add(f"{at}.file", "missing (required): expected the CSV file of the signals (time first), e.g. "
                              "file = \"m_in.csv\"" if file is None else f"expected a file name, got {_show(file)}")
        ok = False
    if interp not in INTERPOLATIONS:
        chk.add(f"{at}.interpolation", f"expected one of {', '.join(map(repr, INTERPOLATIONS))}, got {_show(interp)}")
        ok = False
    if not ok:
        return None
    base = ssp_dir if ssp_dir is not None else path.parent
    return InputTable(component=name, origin=at, file=(base / file).absolute(), interpolation=interp, given=file)


def _loop_keys(exp_raw: Mapping[str, Any], chk: "Checker") -> tuple[float, int]:
    """``[experiment].loop_tolerance`` (a float in (0, 0.1)) and ``loop_max_iterations`` (an integer >= 1):
    how algebraic loops are solved at the communication points (armcosim.master.loops)."""
    tol, its = Experiment.loop_tolerance, Experiment.loop_max_iterations
    if "loop_tolerance" in exp_raw:
        v = exp_raw["loop_tolerance"]
        if not _is_number(v) or isinstance(v, bool) or not (0.0 < v < 0.1):
            chk.add("[experiment].loop_tolerance", f"expected a float in (0, 0.1) (the largest residual of an "
                                                    f"algebraic loop, relative to max(1, |value|)), got {_show(v)}")
        else:
            tol = float(v)
    if "loop_max_iterations" in exp_raw:
        v = exp_raw["loop_max_iterations"]
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            chk.add("[experiment].loop_max_iterations", f"expected an integer >= 1, got {_show(v)}")
        else:
            its = v
    return tol, its


def _adaptive_keys(exp_raw: Mapping[str, Any], chk: "Checker", algo: Any, h: float | None) -> dict:
    """``[experiment]`` ``step_min``, ``step_max`` (s, whole multiples of ``step``, min <= max) and ``rtol``,
    ``atol`` (floats > 0): the step control of ``algorithm = "adaptive"``, refused with any other."""
    out: dict = {}
    given = [k for k in ("step_min", "step_max", "rtol", "atol", "extrapolation") if k in exp_raw]
    if given and algo != "adaptive":
        for k in given:
            chk.add(f"[experiment].{k}", f"used only by algorithm = \"adaptive\" (the step control), got algorithm "
                                         f"= {_show(algo)}; remove it or choose \"adaptive\"")
        return out
    if "extrapolation" in exp_raw:
        v = exp_raw["extrapolation"]
        if v not in EXTRAPOLATIONS:
            chk.add("[experiment].extrapolation", f"expected one of {', '.join(map(repr, EXTRAPOLATIONS))}, got "
                                                  f"{_show(v)}{suggest(v, EXTRAPOLATIONS) if isinstance(v, str) else ''}")
        else:
            out["extrapolation"] = v
    for k in ("rtol", "atol"):
        if k in exp_raw:
            v = exp_raw[k]
            if not _is_number(v) or isinstance(v, bool) or not (0.0 < v < 1.0):
                chk.add(f"[experiment].{k}", f"expected a float in (0, 1), got {_show(v)}")
            else:
                out[k] = float(v)
    for k in ("step_min", "step_max"):
        if k in exp_raw:
            v = exp_raw[k]
            if not _is_number(v) or isinstance(v, bool) or not v > 0:
                chk.add(f"[experiment].{k}", f"expected a step > 0 s, got {_show(v)}")
            elif h is not None and (integer_ratio(v, h) is None or integer_ratio(v, h) < 1):
                chk.add(f"[experiment].{k}", f"expected a whole multiple of step = {h!r} s (adaptive steps are "
                                             f"multiples of step, so events and output rows are landed on), got {v!r}")
            else:
                out[k] = float(v)
    if "step_min" in out and "step_max" in out and out["step_min"] > out["step_max"]:
        chk.add("[experiment].step_min", f"expected step_min <= step_max = {out['step_max']!r}, got {out['step_min']!r}")
    return out


def build_scenario(doc: dict, *, path: Path, sha: str, chk: Checker, stop, step, algorithm, set_, fmu_path,
           overrides: dict, ssp_dir: Path | None = None, text: str | None = None) -> Scenario | None:
    document = MappingProxyType(_freeze(copy.deepcopy(doc)))   # as read, before overrides (Scenario.document)
    chk.unknown_keys(doc, _TOP_KEYS, "")

    description = doc.get("description", "")
    if not isinstance(description, str):
        chk.add("description", f"expected a string, got {_type_name(description)} {_show(description)}")
        description = ""
    metadata = doc.get("metadata", {})
    if not isinstance(metadata, dict):
        chk.add("[metadata]", f"expected a table, got {_type_name(metadata)}")
        metadata = {}

    # ---- components
    comps_raw = doc.get("components")
    if comps_raw is None:
        chk.add("[components]", "missing: expected at least one [components.NAME] table with fmu = \"X.fmu\"")
        comps_raw = {}
    elif not isinstance(comps_raw, dict):
        chk.add("[components]", f"expected a table of [components.NAME] tables, got {_type_name(comps_raw)}")
        comps_raw = {}
    names = list(comps_raw)
    search = [ssp_dir] if ssp_dir is not None else fmu_search_path(path.parent.resolve(), extra=fmu_path)

    # ---- experiment (needed for step_multiple checks)
    exp_raw = doc.get("experiment")
    if exp_raw is None:
        chk.add("[experiment]", "missing: expected a table with stop and step (and optional start, algorithm)")
        exp_raw = {}
    exp_raw = chk.table(exp_raw, "[experiment]") or {}
    chk.unknown_keys(exp_raw, _EXPERIMENT_KEYS, "[experiment]", required=("stop", "step"))
    exp_raw = dict(exp_raw)
    origin_of = {"stop": "[experiment].stop", "step": "[experiment].step", "algorithm": "[experiment].algorithm"}
    for key, val in (("stop", stop), ("step", step), ("algorithm", algorithm)):
        if val is not None:
            exp_raw[key] = val
            origin_of[key] = f"override {key}"
    t0 = chk.number(exp_raw, "start", "[experiment]", default=0.0)
    t1 = chk.number(exp_raw, "stop", "[experiment]", required=True)
    h = chk.number(exp_raw, "step", "[experiment]", required=True)
    n_steps: int | None = None
    if h is not None and h <= 0:
        chk.add(origin_of["step"], f"expected a step > 0 s, got {h!r}")
        h = None
    if t0 is not None and t1 is not None and t1 <= t0:
        chk.add(origin_of["stop"], f"expected stop > start = {t0!r}, got {t1!r}")
        t1 = None
    if t0 is not None and t1 is not None and h is not None:
        n_steps = integer_ratio(t1 - t0, h)
        if n_steps is None:
            r = (t1 - t0) / h
            lo, hi = math.floor(r), math.ceil(r)
            hints = [f"{(t1 - t0) / n:.6g} ({n} steps)" for n in (lo, hi) if n > 0]
            chk.add(origin_of["step"],
                    f"step {h!r} does not divide stop - start = {t1 - t0!r} (ratio {r:.9g} is not an integer); "
                    f"expected a step such that (stop - start)/step is a whole number, e.g. {' or '.join(hints)}")
        elif n_steps < 1:
            chk.add(origin_of["step"], f"expected a step <= stop - start = {t1 - t0!r}, got {h!r}")
            n_steps = None
    algo = exp_raw.get("algorithm", "jacobi")
    if not isinstance(algo, str) or algo not in ALGORITHMS:
        norm = algo.lower().replace("_", "-").replace(" ", "-") if isinstance(algo, str) else None
        if norm in ALGORITHMS or norm == "gaussseidel":
            hint = f" (did you mean '{'gauss-seidel' if norm == 'gaussseidel' else norm}'?)"
        else:
            hint = suggest(algo, ALGORITHMS) if isinstance(algo, str) else ""
        chk.add(origin_of["algorithm"], f"expected one of {', '.join(repr(a) for a in ALGORITHMS)}, got {_show(algo)}{hint}")
        algo = "jacobi"
    order = exp_raw.get("order")
    if order is not None:
        if not isinstance(order, list) or not all(isinstance(o, str) for o in order):
            chk.add("[experiment].order", f"expected an array of component names, got {_show(order)}")
            order = None
        else:
            for o in order:
                if o not in names:
                    chk.add("[experiment].order", f"no component named '{o}'{suggest(o, names)}")
            dup = sorted({o for o in order if order.count(o) > 1})
            if dup:
                chk.add("[experiment].order", f"each component must appear once, got {', '.join(dup)} more than once")
            missing = [n for n in names if n not in order]
            if missing:
                chk.add("[experiment].order", f"expected every component once, missing: {', '.join(missing)}")
            order = tuple(order)
    loop_tol, loop_iter = _loop_keys(exp_raw, chk)
    adaptive = _adaptive_keys(exp_raw, chk, algo, h)

    # ---- components (now that n_steps is known)
    components: list[Component] = []
    for name, craw in comps_raw.items():
        where = f"[components.{name}]"
        if not _NAME_RE.match(name):
            chk.add(where, "expected a component name made of letters, digits, '_' or '-' (no dots), "
                           f"got {name!r}")
        craw = chk.table(craw, where)
        if craw is None:
            continue
        chk.unknown_keys(craw, _COMPONENT_KEYS, where, required=("fmu",))
        fmu = craw.get("fmu")
        fmu_found: Path | None = None
        if fmu is None:
            chk.add(f"{where}.fmu", "missing (required): expected the FMU file name, e.g. fmu = \"plant.fmu\"")
            fmu = ""
        elif not isinstance(fmu, str):
            chk.add(f"{where}.fmu", f"expected a string (file name), got {_type_name(fmu)} {_show(fmu)}")
            fmu = ""
        else:
            fmu_found = find_fmu(fmu, search)
            if fmu_found is None:
                chk.add(f"{where}.fmu", f"file {fmu!r} not found; looked in: " + ", ".join(str(d) for d in search)
                        + " (set ARMCOSIM_FMU_PATH or build the FMUs first)")
        mult = craw.get("step_multiple", 1)
        if not isinstance(mult, int) or isinstance(mult, bool) or mult < 1:
            chk.add(f"{where}.step_multiple", f"expected an integer >= 1, got {_show(mult)}")
            mult = 1
        elif n_steps is not None and n_steps % mult:
            chk.add(f"{where}.step_multiple",
                    f"step_multiple {mult} does not divide the number of steps {n_steps}; expected a divisor of "
                    f"{n_steps} so the component's last step ends at stop")
        interface = craw.get("interface")
        if interface is not None and interface not in _INTERFACES:
            chk.add(f"{where}.interface", f"expected one of {', '.join(map(repr, _INTERFACES))}, got {_show(interface)}")
            interface = None
        solver: dict[str, Any] = {}
        sraw = craw.get("solver")
        if sraw is not None:
            sraw = chk.table(sraw, f"{where}.solver")
            if sraw is not None:
                chk.unknown_keys(sraw, _SOLVER_KEYS, f"{where}.solver")
                method = sraw.get("method", "cvode")
                if method not in SOLVER_METHODS:
                    chk.add(f"{where}.solver.method", f"expected one of {', '.join(SOLVER_METHODS)}, got {_show(method)}")
                solver["method"] = method
                for key in ("rtol", "atol", "max_step"):
                    if key in sraw:
                        x = sraw[key]
                        if isinstance(x, bool) or not isinstance(x, (int, float)) or not x > 0 or x == float("inf"):
                            chk.add(f"{where}.solver.{key}", f"expected a float > 0, got {_show(x)}")
                        else:
                            solver[key] = float(x)
                for key in ("max_event_iterations", "max_events_per_step"):
                    if key in sraw:
                        x = sraw[key]
                        if isinstance(x, bool) or not isinstance(x, int) or x < 1:
                            chk.add(f"{where}.solver.{key}", f"expected an integer >= 1, got {_show(x)}")
                        else:
                            solver[key] = x
                if interface == "co-simulation":
                    chk.add(f"{where}.solver", "a solver is used only with interface = \"model-exchange\" "
                                               "(a co-simulation FMU steps itself)")
        inputs = _input_table(name, craw.get("inputs"), where, path, ssp_dir, chk)
        params_raw = craw.get("parameters", {})
        settings: list[Setting] = []
        if not isinstance(params_raw, dict):
            chk.add(f"{where}.parameters", f"expected a table of name = value, got {_type_name(params_raw)}")
        else:
            for pname, pval in params_raw.items():
                settings += _expand_value(name, pname, pval, f"{where}.parameters.{pname}", chk)
        components.append(Component(name=name, fmu=fmu, fmu_path=fmu_found, parameters=tuple(settings),
                                    step_multiple=mult, interface=interface, solver=MappingProxyType(solver),
                                    inputs=inputs))

    # ---- overrides of parameters
    if set_:
        for ref, val in set_.items():
            where = f"override set {ref!r}"
            sp = _split_ref(ref, where, chk, names)
            if sp is None:
                continue
            comp, var = sp
            new = _expand_value(comp, var, val, f"override {ref}", chk)
            for i, c in enumerate(components):
                if c.name == comp:
                    replaced = {s.variable for s in new}
                    kept = tuple(s for s in c.parameters if s.variable not in replaced)
                    components[i] = replace(c, parameters=kept + tuple(new))

    # ---- connections
    def named(c: Any) -> str | None:                  # a connection is named, not only numbered
        ok = isinstance(c, dict) and isinstance(c.get("from"), str) and isinstance(c.get("to"), str)
        return f"{c['from']} -> {c['to']}" if ok else None

    connections: list[Connection] = []
    for where, craw in chk.tables(doc, "connections", _CONNECTION_KEYS, ("from", "to"), label=named):
        ok = True
        for key in ("from", "to"):
            if key not in craw:
                chk.add(f"{where}.{key}", f"missing (required): expected \"instance.variable\"")
                ok = False
            elif _split_ref(craw[key], f"{where}.{key}", chk, names) is None:
                ok = False
        if ok:
            connections.append(Connection(craw["from"], craw["to"], where))

    # ---- events
    events: list[Event] = []
    for where, eraw in chk.tables(doc, "events", _EVENT_KEYS, ("time", "set")):
        te = chk.number(eraw, "time", where, required=True)
        index = None
        if te is not None and None not in (t0, t1, h):
            file_stop = (doc.get("experiment") or {}).get("stop") if isinstance(doc.get("experiment"), dict) else None
            after_override = (origin_of.get("stop") == "override stop" and _is_number(file_stop)
                              and t1 + GRID_RTOL * abs(h) < te <= file_stop + GRID_RTOL * abs(h))
            if after_override:
                # the run was shortened with --stop/stop=: events the file places later are not
                # reached; say so (they are also absent from run.json's events_applied)
                _log.warning("%s: %s at t = %g s is after the overridden stop %g s: not applied",
                             path.name, where, te, t1)
                continue
            if te < t0 - GRID_RTOL * abs(h) or te > t1 + GRID_RTOL * abs(h):
                chk.add(f"{where}.time", f"expected a time within the experiment [{t0!r}, {t1!r}] s, got {te!r}")
            elif n_steps is not None:
                index = integer_ratio(te - t0, h)
                if index is None:
                    r = (te - t0) / h
                    near = sorted({t0 + math.floor(r) * h, t0 + math.ceil(r) * h})
                    chk.add(f"{where}.time", f"event time {te!r} is not a communication point "
                                             f"(start + k*step with step {h!r}); nearest points: "
                                             + " and ".join(f"{x:.9g}" for x in near))
        sraw = eraw.get("set")
        settings = []
        if sraw is None:
            chk.add(f"{where}.set", "missing (required): expected a table {\"instance.variable\" = value}")
        elif not isinstance(sraw, dict) or not sraw:
            chk.add(f"{where}.set", f"expected a non-empty table {{\"instance.variable\" = value}}, got {_show(sraw)}")
        else:
            for ref, val in _flatten_refs(sraw):
                sp = _split_ref(ref, f"{where}.set.{ref}", chk, names)
                if sp is not None:
                    settings += _expand_value(sp[0], sp[1], val, f"{where}.set.\"{ref}\"", chk)
        if index is not None and settings:
            events.append(Event(te, index, tuple(settings), where))
    events.sort(key=lambda e: e.index)

    # ---- output
    out_raw = doc.get("output", {})
    out_raw = chk.table(out_raw, "[output]") or {}
    chk.unknown_keys(out_raw, _OUTPUT_KEYS, "[output]")
    variables = out_raw.get("variables")
    if variables is not None:
        if not isinstance(variables, list) or not variables:
            chk.add("[output].variables", f"expected a non-empty array of \"instance.variable\", got {_show(variables)}")
            variables = None
        else:
            good = []
            for j, ref in enumerate(variables, start=1):
                if _split_ref(ref, f"[output].variables[{j}]", chk, names) is not None:
                    good.append(ref)
            variables = tuple(good)
    interval = 1
    oi = chk.number(out_raw, "output_interval", "[output]")
    if oi is not None and h is not None:
        m = integer_ratio(oi, h) if oi > 0 else None
        if m is None or m < 1:
            chk.add("[output].output_interval", f"expected a positive multiple of step {h!r}, got {oi!r}")
        else:
            interval = m

    summary = metadata.get("summary")
    if summary is not None:
        if not isinstance(summary, list) or not all(isinstance(s, str) for s in summary):
            chk.add("[metadata].summary", f"expected an array of \"instance.variable\" strings, got {_show(summary)}")
        else:
            for j, ref in enumerate(summary, start=1):
                _split_ref(ref, f"[metadata].summary[{j}]", chk, names)

    if chk.problems or n_steps is None:
        # still build what can be built, so that the checks against the modelDescriptions can
        # run on the components whose FMUs were found (all problems are reported at once)
        if None not in (t0, t1, h) and t1 > t0 and h > 0 and algo in ALGORITHMS:
            found = tuple(c for c in components if c.fmu_path is not None)
            chk.partial = Scenario(
                path=path.resolve(), sha256=sha, description=description, components=found,
                connections=tuple(connections),
                experiment=Experiment(start=t0, stop=t1, step=h, n_steps=n_steps or 1, algorithm=algo,
                                      order=order if order and len(order) == len(found) else ()),
                events=tuple(events), output=Output(variables=variables, interval=interval),
                metadata=MappingProxyType(_freeze(metadata)), overrides=MappingProxyType(overrides),
                lines=MappingProxyType(dict(chk.lines)))      # the FMU checks of a partial say lines too
        return None
    experiment = Experiment(start=t0, stop=t1, step=h, n_steps=n_steps, algorithm=algo, order=order,
                            loop_tolerance=loop_tol, loop_max_iterations=loop_iter, **adaptive)
    return Scenario(path=path.resolve(), sha256=sha, description=description, components=tuple(components),
                    connections=tuple(connections), experiment=experiment, events=tuple(events),
                    output=Output(variables=variables, interval=interval),
                    metadata=MappingProxyType(_freeze(metadata)), overrides=MappingProxyType(overrides),
                    document=document, text=text, lines=MappingProxyType(dict(chk.lines)))


def _flatten_refs(table: dict, prefix: str = "") -> list[tuple[str, Any]]:
    """``set = {plant.m_b = 3}`` (unquoted dotted key) parses as nested tables; flatten it back."""
    out = []
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict) and v:
            out += _flatten_refs(v, key)
        else:
            out.append((key, v))
    return out


def _freeze(obj: Any) -> Any:
    if isinstance(obj, dict):
        return MappingProxyType({k: _freeze(v) for k, v in obj.items()})
    if isinstance(obj, list):
        return tuple(_freeze(v) for v in obj)
    return obj
