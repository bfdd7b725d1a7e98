"""The Python API in one place (documented in ``docs/api.md``).

Load, change and run scenarios; read, compare and plot results; sweep.  A changed
scenario goes through the same checks as a scenario file: :func:`with_parameters`,
:func:`with_experiment` and :func:`with_connections` return a new frozen
:class:`~armcosim.scenario.Scenario` or raise :class:`~armcosim.errors.ScenarioError`
with the problems, exactly as ``load_scenario`` (file-level checks) and
``check_scenario`` (against the FMUs' modelDescriptions) would.

Parameter and experiment changes are recorded as overrides (``run.json`` and plot
legends show them, and a rerun applies them); connection changes rewrite the
scenario document (``run.json`` then holds the changed text).
"""
from __future__ import annotations

import copy
import hashlib
import os
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .errors import ScenarioError

__all__ = ["compare", "load_result", "load_scenario", "load_scenario_text", "overlay", "run_scenario",
           "scenario_document", "sweep", "with_connections", "with_experiment", "with_parameters"]


def load_scenario(path, **kw):
    """:func:`armcosim.scenario.load_scenario` (see there)."""
    from .scenario import load_scenario as _load
    return _load(path, **kw)


def run_scenario(scenario, **kw):
    """:func:`armcosim.master.run_scenario` (see there)."""
    from .master import run_scenario as _run
    return _run(scenario, **kw)


def load_result(directory):
    """:func:`armcosim.results.load`: a run folder as a :class:`~armcosim.results.SimulationResult`."""
    from .results import load
    return load(directory)


def sweep(scenario, vary=None, **kw):
    """:func:`armcosim.sweep.sweep`: returns a :class:`~armcosim.sweep.SweepResult` (``.rows``,
    ``.to_pandas()``); ``vary=None``: the scenario's ``[sweep]`` table; ``metrics={name: f}``."""
    from .sweep import sweep as _sweep
    return _sweep(scenario, vary, **kw)


def compare(a, b, names=None):
    """:func:`armcosim.results.compare`: per column, the largest difference of two runs."""
    from .results import compare as _compare
    return _compare(a, b, names)


def overlay(results, names=(), *, out=None, title=None, events=True, overwrite=False, notes=None):
    """One figure per variable with every result drawn on it (legend: each run's label
    with its overrides), event times marked, partial runs marked; ``out``: a folder to
    save PNGs in.  Returns the list of matplotlib figures (or the saved paths with ``out``).
    """
    from .overlay import plot_variables
    return plot_variables(list(results), list(names), out=out, title=title, events=events, overwrite=overwrite,
                          notes=notes)


# --------------------------------------------------------------------------- scenario document


def toml_dumps(doc: Mapping[str, Any]) -> str:
    """A scenario document as TOML text (tables, arrays of tables, scalars, arrays): what
    :func:`tomllib.loads` reads back into the same document."""
    from .scenario.ssp import toml_key, toml_value

    lines: list[str] = []

    def is_tables(v: Any) -> bool:
        return isinstance(v, (list, tuple)) and bool(v) and all(isinstance(x, Mapping) for x in v)

    def emit(table: Mapping[str, Any], prefix: str) -> None:
        for k, v in table.items():
            if not isinstance(v, Mapping) and not is_tables(v):
                lines.append(f"{toml_key(k)} = {toml_value(v)}")
        for k, v in table.items():
            name = f"{prefix}.{toml_key(k)}" if prefix else toml_key(k)
            if isinstance(v, Mapping):
                lines.extend(["", f"[{name}]"])
                emit(v, name)
            elif is_tables(v):
                for item in v:
                    lines.extend(["", f"[[{name}]]"])
                    emit(item, name)

    emit(doc, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def scenario_document(scenario) -> dict:
    """The scenario's document (its TOML tables as dicts and lists), before overrides; a
    deep copy, safe to change and pass to :func:`load_scenario_text` via ``document=``."""
    doc = getattr(scenario, "document", None)
    if doc is None:
        p = Path(scenario.path)
        if p.suffix.lower() == ".ssp":
            from .scenario.toml import ssp_document
            doc = ssp_document(p, scenario.sha256)[0]
        else:
            raw = p.read_bytes()
            if hashlib.sha256(raw).hexdigest() != scenario.sha256:
                raise ScenarioError(str(p), ["the file changed since the scenario was loaded; load it again"])
            doc = tomllib.loads(raw.decode("utf-8"))
    return copy.deepcopy(_thaw(doc))


def _thaw(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {k: _thaw(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_thaw(v) for v in obj]
    return obj


def load_scenario_text(text: str | None = None, *, path: str | os.PathLike, document: dict | None = None,
                       fmus: Mapping[str, str] | None = None, stop=None, step=None, algorithm=None,
                       set: Mapping[str, Any] | None = None, fmu_path=None, origin: str | None = None,
                       check: bool = False):
    """A scenario from TOML ``text`` (or a ``document``), checked as a file at ``path``
    would be (FMUs are looked up from ``path``'s folder); ``fmus``: ``{component: file}``
    replaces the FMU files named in the text; ``check``: also check against the FMUs.
    """
    from .scenario.toml import build_scenario, Checker

    path = Path(path)
    if document is None:
        try:
            document = tomllib.loads(text or "")
        except tomllib.TOMLDecodeError as e:
            raise ScenarioError(origin or str(path), [f"{path.name}: not valid TOML: {e}"]) from None
    doc = copy.deepcopy(document)
    for name, f in (fmus or {}).items():
        if isinstance(doc.get("components"), dict) and isinstance(doc["components"].get(name), dict):
            doc["components"][name]["fmu"] = str(f)
    if text is None:
        text_made = toml_dumps(document)
    sha = hashlib.sha256((text if text is not None else text_made).encode()).hexdigest()
    if isinstance(fmu_path, (str, os.PathLike)):
        fmu_path = [fmu_path]
    overrides: dict[str, Any] = {k: v for k, v in (("stop", stop), ("step", step), ("algorithm", algorithm))
                                 if v is not None}
    if set:
        overrides["set"] = dict(set)
    if fmu_path:
        overrides["fmu_path"] = [str(p) for p in fmu_path]
    from .scenario.lines import key_lines
    chk = Checker(path, key_lines(text) if text else None)
    for p in fmu_path or ():
        if not Path(p).is_dir():
            chk.add("fmu_path", f"{p}: {'is not a folder' if Path(p).exists() else 'no such folder'}; "
                                "expected a folder to search for FMUs")
    sc = build_scenario(doc, path=path, sha=sha, chk=chk, stop=stop, step=step, algorithm=algorithm, set_=set,
                fmu_path=list(fmu_path or []), overrides=overrides, text=text)
    if chk.problems:
        raise ScenarioError(origin or str(path), chk.problems,
                            note="(variables, causalities, units and values are checked against the FMUs' "
                                 "modelDescriptions once these are fixed)")
    if check:
        from .master import check_scenario
        check_scenario(sc)
    return sc


def _rebuild(sc, *, document: dict | None = None, overrides: Mapping[str, Any] | None = None, check: bool = True):
    ov = dict(sc.overrides if overrides is None else overrides)
    text = getattr(sc, "text", None) if document is None else None     # the same document: keep its text
    return load_scenario_text(text, path=sc.path, document=scenario_document(sc) if document is None else document,
                              stop=ov.get("stop"), step=ov.get("step"), algorithm=ov.get("algorithm"),
                              set=ov.get("set"), fmu_path=ov.get("fmu_path"), check=check)


def with_parameters(scenario, values: Mapping[str, Any], *, check: bool = True):
    """A copy of ``scenario`` with parameter values changed: ``{"plant.m_b": 3.0,
    "controller.kp": [200.0, 200.0]}`` (a vector's base name sets every element).  Later
    changes win over earlier ones and over the file; recorded as overrides (``set``).
    """
    new = dict(values)
    ov = dict(scenario.overrides)
    sets = dict(ov.get("set") or {})
    for key, val in new.items():
        # a vector set as a whole replaces element overrides given before, and vice versa
        base = key.split("[", 1)[0]
        for old in list(sets):
            if old == key or (old.split("[", 1)[0] == base and ("[" not in key or "[" not in old)):
                del sets[old]
        sets[key] = list(val) if isinstance(val, tuple) else val
    ov["set"] = sets
    return _rebuild(scenario, overrides=ov, check=check)


def with_experiment(scenario, *, check: bool = True, start: float | None = None, stop: float | None = None,
                    step: float | None = None, algorithm: str | None = None, order: Sequence[str] | None = None,
                    output_interval: float | None = None):
    """A copy with the experiment changed (``stop``, ``step``, ``algorithm`` recorded as
    overrides; ``start``, ``order``, ``output_interval`` written into the document)."""
    ov = dict(scenario.overrides)
    for key, val in (("stop", stop), ("step", step), ("algorithm", algorithm)):
        if val is not None:
            ov[key] = val
    doc = None
    if start is not None or order is not None or output_interval is not None:
        doc = scenario_document(scenario)
        exp = doc.setdefault("experiment", {})
        if start is not None:
            exp["start"] = start
        if order is not None:
            exp["order"] = list(order)
        if output_interval is not None:
            doc.setdefault("output", {})["output_interval"] = output_interval
    return _rebuild(scenario, document=doc, overrides=ov, check=check)


def _pair(item: Any) -> tuple[str, str]:
    if isinstance(item, str):
        if "->" not in item:
            raise ScenarioError("connections", [f"expected 'from -> to' (e.g. 'controller.tau -> plant.tau'), "
                                                f"got {item!r}"])
        a, b = (s.strip() for s in item.split("->", 1))
        return a, b
    if isinstance(item, Mapping):
        return str(item["from"]), str(item["to"])
    a, b = item
    return str(a), str(b)


def with_connections(scenario, *, add: Iterable[Any] = (), remove: Iterable[Any] = (), check: bool = True):
    """A copy with connections removed and added; each one is ``"a.y -> b.u"``, a pair
    ``("a.y", "b.u")`` or ``{"from": ..., "to": ...}``.  Removing a connection the
    scenario does not have is an error listing the ones it has."""
    doc = scenario_document(scenario)
    conns = list(doc.get("connections") or [])
    have = [(c.get("from"), c.get("to")) for c in conns if isinstance(c, Mapping)]
    problems = []
    for item in remove:
        a, b = _pair(item)
        if (a, b) not in have:
            listed = "; ".join(f"{x} -> {y}" for x, y in have) or "(none)"
            problems.append(f"cannot remove connection {a} -> {b}: the scenario has no such connection; "
                            f"it has: {listed}")
            continue
        i = have.index((a, b))
        del have[i]
        del conns[i]
    if problems:
        raise ScenarioError(str(scenario.path), problems)
    for item in add:
        a, b = _pair(item)
        conns.append({"from": a, "to": b})
    doc["connections"] = conns
    return _rebuild(scenario, document=doc, check=check)
