"""Scenario documents and changed scenarios, checked like a scenario file (no FMU opened).

A :class:`~armcosim.scenario.Scenario` is frozen data.  The functions here make a new one
from its document (:func:`scenario_document`) and its overrides, through the same
file-level checks as :func:`~armcosim.scenario.load_scenario` (keys, types, time grid,
connections): :func:`with_parameters`, :func:`with_experiment`, :func:`with_connections`,
:func:`load_scenario_text`.  The checks against the FMUs' modelDescriptions are
:func:`armcosim.master.check_scenario`'s; :mod:`armcosim.api` offers the same functions
with those checks added (its default).

Parameter and experiment changes are recorded as overrides (``run.json`` and plot legends
show them, and a rerun applies them); connection changes rewrite the scenario document
(``run.json`` then holds the changed text).
"""
from __future__ import annotations

import copy
import hashlib
import math
import os
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from .lines import key_lines
from .model import Scenario
from .toml import Checker, build_scenario, ssp_document

__all__ = ["load_scenario_text", "scenario_document", "toml_dumps", "with_connections", "with_experiment",
           "with_inputs", "with_parameters"]


def _toml_key(key: str) -> str:
    return key if key.replace("_", "").replace("-", "").isalnum() else '"' + key.replace('"', '\\"') + '"'


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} to TOML")


def toml_dumps(doc: Mapping[str, Any], *, header: str = "") -> str:
    """A scenario document as TOML text, what :func:`tomllib.loads` reads back into the same document.

    The one TOML writer of the package: scenario documents built by the edits below, read
    from an SSP archive (:func:`armcosim.scenario.ssp.scenario_document_from_ssp`) or made
    for provenance.

    Parameters
    ----------
    doc : Mapping
        Tables (mappings), arrays of tables (sequences of mappings), scalars and arrays.
    header : str, optional
        Text written first as ``#`` comment lines (one per line of ``header``), e.g. where
        the document came from.

    Returns
    -------
    str
    """
    lines: list[str] = [f"# {line}" for line in header.splitlines()]

    def is_tables(v: Any) -> bool:
        return isinstance(v, (list, tuple)) and bool(v) and all(isinstance(x, Mapping) for x in v)

    def emit(table: Mapping[str, Any], prefix: str) -> None:
        for k, v in table.items():
            if not isinstance(v, Mapping) and not is_tables(v):
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in table.items():
            name = f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k)
            if isinstance(v, Mapping):
                lines.extend(["", f"[{name}]"])
                emit(v, name)
            elif is_tables(v):
                for item in v:
                    lines.extend(["", f"[[{name}]]"])
                    emit(item, name)

    emit(doc, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def scenario_document(scenario: Scenario) -> dict:
    """The scenario's document (its TOML tables as dicts and lists), before overrides.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    dict
        A deep copy, safe to change and pass to :func:`load_scenario_text` as ``document=``.

    Raises
    ------
    ScenarioError
        The scenario kept no document and its file changed since it was loaded.
    """
    doc = getattr(scenario, "document", None)
    if doc is None:
        p = Path(scenario.path)
        if p.suffix.lower() == ".ssp":
            doc = ssp_document(p, scenario.sha256)[0]
        else:
            raw = p.read_bytes()
            if hashlib.sha256(raw).hexdigest() != scenario.sha256:
                raise ScenarioError(str(p), ["the file changed since the scenario was loaded; load it again"])
            doc = tomllib.loads(raw.decode("utf-8"))
    return copy.deepcopy(_thaw(doc))


def _thaw(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _thaw(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_thaw(v) for v in obj]
    return obj


def load_scenario_text(text: str | None = None, *, path: str | os.PathLike, document: dict | None = None,
                       fmus: Mapping[str, str] | None = None, stop: float | None = None, step: float | None = None,
                       algorithm: str | None = None, set: Mapping[str, Any] | None = None,
                       fmu_path: Sequence[str | os.PathLike] | str | os.PathLike | None = None,
                       origin: str | None = None) -> Scenario:
    """A scenario from TOML ``text`` (or a ``document``), checked as a file at ``path`` would be.

    Parameters
    ----------
    text : str, optional
        The TOML text (its lines are named in messages).
    path : path-like
        Where the scenario is taken to be: FMUs are looked up from its folder, messages name it.
    document : dict, optional
        The tables instead of ``text`` (as from :func:`scenario_document`).
    fmus : mapping, optional
        ``{component: file}`` replacing the FMU files named in the text.
    stop, step, algorithm, set, fmu_path
        Overrides, as :func:`armcosim.scenario.load_scenario` takes them.
    origin : str, optional
        What a ScenarioError names instead of ``path`` (e.g. the run.json it came from).

    Returns
    -------
    Scenario
        Checked like a file at ``path``; every file-level problem is raised at once as a
        :class:`~armcosim.errors.ScenarioError`.
    """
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
    sha = hashlib.sha256((text if text is not None else toml_dumps(document)).encode()).hexdigest()
    if isinstance(fmu_path, (str, os.PathLike)):
        fmu_path = [fmu_path]
    overrides: dict[str, Any] = {k: v for k, v in (("stop", stop), ("step", step), ("algorithm", algorithm))
                                 if v is not None}
    if set:
        overrides["set"] = dict(set)
    if fmu_path:
        overrides["fmu_path"] = [str(p) for p in fmu_path]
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
    return sc


def _rebuild(sc: Scenario, *, document: dict | None = None, overrides: Mapping[str, Any] | None = None) -> Scenario:
    ov = dict(sc.overrides if overrides is None else overrides)
    text = getattr(sc, "text", None) if document is None else None     # the same document: keep its text
    return load_scenario_text(text, path=sc.path, document=scenario_document(sc) if document is None else document,
                              stop=ov.get("stop"), step=ov.get("step"), algorithm=ov.get("algorithm"),
                              set=ov.get("set"), fmu_path=ov.get("fmu_path"))


def with_parameters(scenario: Scenario, values: Mapping[str, Any]) -> Scenario:
    """A copy of ``scenario`` with parameter values changed, recorded as overrides (``set``).

    Parameters
    ----------
    scenario : Scenario
    values : mapping
        ``{"plant.m_b": 3.0, "controller.kp": [200.0, 200.0]}``; a vector's base name sets
        every element.  Later changes win over earlier ones and over the file; a vector set
        as a whole replaces element overrides given before, and vice versa.

    Returns
    -------
    Scenario
    """
    ov = dict(scenario.overrides)
    sets = dict(ov.get("set") or {})
    for key, val in dict(values).items():
        base = key.split("[", 1)[0]
        for old in list(sets):
            if old == key or (old.split("[", 1)[0] == base and ("[" not in key or "[" not in old)):
                del sets[old]
        sets[key] = list(val) if isinstance(val, tuple) else val
    ov["set"] = sets
    return _rebuild(scenario, overrides=ov)


def with_experiment(scenario: Scenario, *, start: float | None = None, stop: float | None = None,
                    step: float | None = None, algorithm: str | None = None, order: Sequence[str] | None = None,
                    output_interval: float | None = None) -> Scenario:
    """A copy with the experiment changed.

    Parameters
    ----------
    scenario : Scenario
    stop, step : float, optional
        Stop time and base step (s), recorded as overrides.
    algorithm : str, optional
        Recorded as an override.
    start : float, optional
        Start time (s), written into the document.
    order : sequence of str, optional
        ``[experiment].order``, written into the document.
    output_interval : float, optional
        ``[output].output_interval`` (s), written into the document.

    Returns
    -------
    Scenario
    """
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
    return _rebuild(scenario, document=doc, overrides=ov)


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


def with_connections(scenario: Scenario, *, add: Iterable[Any] = (), remove: Iterable[Any] = ()) -> Scenario:
    """A copy with connections removed, then added (the document is rewritten).

    Parameters
    ----------
    scenario : Scenario
    add, remove : iterable, optional
        Connections, each ``"a.y -> b.u"``, a pair ``("a.y", "b.u")`` or
        ``{"from": ..., "to": ...}``.  Removing a connection the scenario does not have is
        an error listing the ones it has.

    Returns
    -------
    Scenario
    """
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
    return _rebuild(scenario, document=doc)


def with_inputs(scenario: Scenario, inputs: Mapping[str, Any], *, interpolation: str = "linear") -> Scenario:
    """A copy of ``scenario`` whose components get signal tables (``[components.NAME].inputs``).

    Parameters
    ----------
    scenario : Scenario
    inputs : mapping
        ``{component: table}``; a table is a CSV file (path), a numpy structured array with
        ``time`` first (what ``fmpy.simulate_fmu(input=...)`` takes) or a mapping of names to 1-D
        arrays (``{"time": t, "u": u}``). Columns name the component's inputs
        (:mod:`armcosim.scenario.signal_table`). A table given here replaces the file's.
    interpolation : {"linear", "hold"}

    Returns
    -------
    Scenario
        Tables are read and checked against the FMUs by ``armcosim.master.check_scenario``
        (``armcosim.api.with_inputs`` does it). Apply this last: ``with_parameters`` and the other
        edits rebuild a scenario from its document, which holds only tables given in the file.
    """
    from dataclasses import replace

    from .signal_table import INTERPOLATIONS, InputTable
    from .toml import suggest

    problems = []
    if interpolation not in INTERPOLATIONS:
        problems.append(f"interpolation: expected one of {', '.join(map(repr, INTERPOLATIONS))}, got {interpolation!r}")
    names = scenario.component_names
    for comp in inputs:
        if comp not in names:
            problems.append(f"inputs: no component {comp!r}{suggest(comp, names)}; the scenario has {', '.join(names)}")
    if problems:
        raise ScenarioError(str(scenario.path), problems)
    comps = []
    for c in scenario.components:
        if c.name in inputs:
            table = inputs[c.name]
            spec = (InputTable(component=c.name, origin=f"inputs[{c.name!r}]", file=Path(table).absolute(),
                               interpolation=interpolation, given=str(table)) if isinstance(table, (str, os.PathLike)) else
                    InputTable(component=c.name, origin=f"inputs[{c.name!r}]", data=table, interpolation=interpolation))
            c = replace(c, inputs=spec)
        comps.append(c)
    return replace(scenario, components=tuple(comps))
