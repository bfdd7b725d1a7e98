"""SSP 1.0 archives: import any SSP as scenario data (the writer is :mod:`armcosim.master.ssp_export`).

An SSP (System Structure and Parameterization, Modelica Association, version 1.0) archive
is a zip file with ``SystemStructure.ssd`` at its root and, here, the FMUs under
``resources/``. :func:`armcosim.master.ssp_export.export_ssp` writes

- one ``ssd:Component`` per scenario component (``source="resources/<fmu>"``) with a
  ``ssd:Connector`` for each of its inputs, outputs and bound parameters (units from the
  modelDescription, ``ssd:Units`` with the SI base-unit exponents);
- the component's parameters as a ``ssd:ParameterBinding`` with inline
  ``ssd:ParameterValues/ssv:ParameterSet`` (or, with ``ssv=True``, a ``source`` pointing at
  ``resources/<component>.ssv``);
- one ``ssd:Connection`` per scalar link (vector shorthand already expanded by the master's
  :func:`~armcosim.master.resolve`);
- ``ssd:DefaultExperiment`` (start, stop) holding an ``org.armcosim.experiment`` annotation with
  the step size and algorithm, which SSP 1.0 has no attribute for (read at the root too, where
  earlier exports put it); optionally an ``org.openmodelica`` fixed-step master annotation on
  the system, for OMSimulator.

:func:`load_ssp` goes the other way for any SSP 1.0 archive, ours or not, and returns the
scenario data (components, parameters, connections, experiment);
:func:`scenario_document_from_ssp` returns it as a document shaped like a scenario TOML,
with the folder the FMUs were extracted to, for :func:`armcosim.run_scenario`.

What SSP 1.0 cannot express and the importer rejects (with every problem listed): nested
systems, system-level connectors used in connections, connection transformations, parameter
mappings, and parameter units that differ from the FMU's.
"""
from __future__ import annotations

import math
import os
import shutil
from pathlib import Path
from xml.etree import ElementTree as ET

from ..archive import SafeArchive, check_fmu, element_count, make_extraction_dir, open_archive, remove_extraction_dir, safe_name
from ..errors import ScenarioError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "armcosim": "https://armcosim.invalid/ssp/experiment/1.0",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
#: Annotation type of the experiment settings SSP 1.0 has no attributes for.
ANNOTATION_TYPE = "org.armcosim.experiment"
FMU_MIME = "application/x-fmu-sharedlibrary"

for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)


def qname(prefix: str, tag: str) -> str:
    """The ElementTree name ``{uri}tag`` of ``prefix:tag`` (prefixes of :data:`NS`)."""
    return f"{{{NS[prefix]}}}{tag}"


def format_value(value) -> str:
    """A parameter value as SSP writes it (``true``/``false``, floats by ``repr``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


# ---------------------------------------------------------------------------------- import


class _Budget:
    """XML elements one SSP may make armcosim handle: its SSD and SSVs together, an SSV
    counted again each time another binding uses it (57 KB of SSD naming one large SSV from
    thousands of bindings once took 2.1 GB, issue 26)."""

    def __init__(self, limit: int, path: Path):
        self.limit, self.path, self.n = limit, path, 0

    def take(self, k: int) -> None:
        self.n += k
        if self.n > self.limit:
            raise ScenarioError(str(self.path), [
                f"the SSP has more than {self.limit} XML elements (its SSD and SSVs, an SSV counted once per "
                "binding that uses it); refused (set ARMCOSIM_MAX_XML_ELEMENTS to allow more)"])


def parse_xml(data: bytes | str, *, budget: _Budget | None = None) -> tuple[ET.Element, dict[ET.Element, int]]:
    """An XML document as an ElementTree and the line (1-based) each element starts on.

    ``ElementTree.fromstring`` keeps no line numbers; this builds the same tree (``{uri}tag``
    names, attributes, text and tails) through expat directly, which reports
    ``CurrentLineNumber`` at each start tag.

    Raises
    ------
    xml.etree.ElementTree.ParseError
        Not well-formed (the message says line and column, as ``fromstring``'s does).
    """
    from xml.parsers import expat

    if budget is not None:         # counted before a tree is built (ARMCOSIM_MAX_XML_ELEMENTS)
        budget.take(element_count(data if isinstance(data, bytes) else data.encode()))
    builder = ET.TreeBuilder()
    lines: dict[ET.Element, int] = {}
    parser = expat.ParserCreate(namespace_separator="}")
    parser.buffer_text = True

    def name(n: str) -> str:
        return "{" + n if "}" in n else n

    def start(tag, attrs):
        el = builder.start(name(tag), {name(k): v for k, v in attrs.items()})
        lines[el] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: builder.end(name(tag))
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        err = ET.ParseError(str(exc))
        err.position = (exc.lineno, exc.offset)
        raise err from None
    return builder.close(), lines


def _value(typed: ET.Element, problems: list[str], where: str):
    kind = typed.tag.split("}")[-1]
    text = typed.get("value")
    if text is None:
        problems.append(f"{where}: ssv:{kind} without a value attribute")
        return None
    try:
        if kind == "Real":
            return float(text)
        if kind in ("Integer", "Enumeration"):
            return int(text)
        if kind == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise ValueError(text)
            return text in ("true", "1")
        if kind == "String":
            return text
    except ValueError:
        problems.append(f"{where}: expected a {kind} value, got {text!r}")
        return None
    problems.append(f"{where}: parameter type ssv:{kind} is not supported (Real, Integer, Boolean, String)")
    return None


def _parameter_set(pset: ET.Element, problems: list[str], where: str, at) -> dict[str, tuple]:
    """``{name: (value, unit, element)}`` of an ``ssv:ParameterSet``; ``at(element)`` prefixes
    a problem with the file and line of that element."""
    out = {}
    for p in pset.iterfind("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        typed = next(iter(p), None)
        if name is None or typed is None:
            problems.append(f"{at(p)}{where}: ssv:Parameter needs a name and one typed child")
            continue
        value = _value(typed, problems, f"{at(p)}{where}: parameter {name}")
        if value is not None:
            out[name] = (value, typed.get("unit"), p)
    return out


def _read_member(z: SafeArchive, source: str, problems, where) -> bytes | None:
    entry = safe_name(source)
    if entry is None or entry not in z:
        problems.append(f"{where}: {source!r} is not in the archive")
        return None
    return z.read_text(entry)


SSD = "SystemStructure.ssd"


class _Lines:
    """Where each element came from: ``"N of FILE"`` (FILE: the SSD, or an ``.ssv`` in the archive)."""

    def __init__(self):
        self.of: dict[ET.Element, str] = {}

    def add(self, lines: dict[ET.Element, int], member: str) -> None:
        self.of.update((el, f"{n} of {member}") for el, n in lines.items())

    def at(self, el: ET.Element | None) -> str:
        """A problem's prefix: ``"SystemStructure.ssd: line 12: "``."""
        return _prefix(self.of.get(el) if el is not None else None)


def _prefix(where: str | None) -> str:
    """``"12 of SystemStructure.ssd"`` -> ``"SystemStructure.ssd: line 12: "`` (``""`` for None)."""
    if not where:
        return ""
    n, member = where.split(" of ", 1)
    return f"{member}: line {n}: "


def _count_ssv_uses(z: SafeArchive, system: ET.Element, budget: _Budget) -> dict[str, bytes]:
    """The SSVs the components bind (member -> bytes, each read once), after taking from
    ``budget`` the elements of each SSV once per binding that uses it: refused before any
    parameter is handled, however often one SSV is bound."""
    uses = [safe_name(b.get("source")) for b in system.iterfind(
        "ssd:Elements/ssd:Component/ssd:ParameterBindings/ssd:ParameterBinding", NS) if b.get("source")]
    data = {m: z.read_text(m) for m in dict.fromkeys(uses) if m and m in z}
    counts = {m: element_count(d) for m, d in data.items()}
    budget.take(sum(counts.get(m, 0) for m in uses))
    return data


def load_ssp(path: str | os.PathLike) -> dict:
    """The scenario data of an SSP 1.0 archive.

    Parameters
    ----------
    path : path-like
        A ``.ssp`` file (zip with ``SystemStructure.ssd``).

    Returns
    -------
    dict
        ``{"name", "description", "components": {name: {"source", "parameters"}},
        "connections": [(from, to), ...], "experiment": {"start", "stop", "step",
        "algorithm"}, "lines": {place: "N of FILE"}}`` where ``source`` is the FMU's path
        inside the archive, ``parameters`` maps variable names to values, ``from``/``to``
        are ``"component.variable"``, experiment entries are present only when the SSP says
        them (``step``/``algorithm`` come from the armcosim annotation), and ``lines`` gives
        the line of the element behind each place of the scenario document
        (``[components.plant].parameters.m_b`` -> ``"31 of SystemStructure.ssd"``), in the
        form of :func:`armcosim.scenario.lines.key_lines`.

    Raises
    ------
    ScenarioError
        Listing everything in the archive that cannot be turned into a scenario, each with
        the file in the archive and the line.
    """
    path = Path(path)
    problems: list[str] = []
    z = open_archive(path, what="SSP")        # an untrusted archive: names, entry count and size checked
    src = _Lines()
    at = src.at
    places: dict[str, ET.Element] = {}
    budget = _Budget(z.limits.max_elements, path)
    ssvs: dict[str, ET.Element] = {}     # each SSV parsed once
    with z:
        try:
            root, lines = parse_xml(z.read_text(SSD), budget=budget)
        except KeyError:
            raise ScenarioError(str(path), [f"no {SSD} at the root of the archive"]) from None
        except ET.ParseError as exc:
            raise ScenarioError(str(path), [f"{SSD}: {exc}"]) from None
        src.add(lines, SSD)
        if root.tag != qname("ssd", "SystemStructureDescription"):
            raise ScenarioError(str(path), [f"{SSD}: line {lines[root]}: root element {root.tag}, expected "
                                            f"ssd:SystemStructureDescription of SSP 1.0"])
        system = root.find("ssd:System", NS)
        if system is None:
            raise ScenarioError(str(path), [f"{SSD}: no ssd:System"])
        out = {"name": root.get("name") or system.get("name") or path.stem,
               "description": system.get("description") or root.get("description") or "",
               "components": {}, "connections": [], "experiment": {}}
        places["description"] = system
        for sub in system.iterfind("ssd:Elements/ssd:System", NS):
            problems.append(f"{at(sub)}ssd:System {sub.get('name')!r}: nested systems are not supported; flatten it")
        bindings = system.find("ssd:ParameterBindings", NS)
        if bindings is not None:
            problems.append(f"{at(bindings)}ssd:System: system-level ParameterBindings are not supported; bind "
                            "parameters on the components")
        ssv_bytes = _count_ssv_uses(z, system, budget)
        for comp in system.iterfind("ssd:Elements/ssd:Component", NS):
            cname = comp.get("name")
            where = f"ssd:Component {cname!r}"
            places[f"[components.{cname}]"] = comp
            ctype = comp.get("type", FMU_MIME)
            if ctype != FMU_MIME:
                problems.append(f"{at(comp)}{where}: type {ctype!r}, expected {FMU_MIME!r}")
            source = comp.get("source")
            if not source:
                problems.append(f"{at(comp)}{where}: no source")
                continue
            entry = safe_name(source)
            if entry is None or entry not in z:
                problems.append(f"{at(comp)}{where}: source {source!r} is not in the archive (FMUs must be inside)")
                entry = source
            params: dict[str, tuple] = {}
            for b in comp.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                places.setdefault(f"[components.{cname}].parameters", b)
                prefix = b.get("prefix") or ""
                mapping = b.find("ssd:ParameterMapping", NS)
                if mapping is not None:
                    problems.append(f"{at(mapping)}{where}: ssd:ParameterMapping is not supported")
                sets = []
                member = safe_name(b.get("source") or "")
                if member in ssvs:
                    sets.append(ssvs[member])
                elif b.get("source"):
                    data = ssv_bytes.get(member) or _read_member(z, b.get("source"), problems, f"{at(b)}{where}")
                    if data is not None:
                        try:
                            ssv, ssv_lines = parse_xml(data)
                            src.add(ssv_lines, member or b.get("source"))
                            ssvs[member] = ssv
                            sets.append(ssv)
                        except ET.ParseError as exc:
                            problems.append(f"{at(b)}{where}: {b.get('source')}: {exc}")
                sets += b.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
                for pset in sets:
                    for pname, (value, unit, el) in _parameter_set(pset, problems, where, at).items():
                        if prefix and not pname.startswith(prefix):
                            continue
                        params[pname[len(prefix):]] = (value, unit)
                        places[f"[components.{cname}].parameters.{pname[len(prefix):]}"] = el
            out["components"][cname] = {"source": entry, "parameters": params}
        for c in system.iterfind("ssd:Connections/ssd:Connection", NS):
            a, av, b, bv = (c.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
            where = f"ssd:Connection {a}.{av} -> {b}.{bv}"
            if not a or not b:
                problems.append(f"{at(c)}{where}: connections to the system's own connectors are not supported")
                continue
            if len(c):
                problems.append(f"{at(c)}{where}: transformations ({', '.join(e.tag.split('}')[-1] for e in c)}) "
                                "are not supported")
            out["connections"].append((f"{a}.{av}", f"{b}.{bv}"))
            places[f"[[connections]] #{len(out['connections'])}"] = c
        de = root.find("ssd:DefaultExperiment", NS)
        if de is not None:
            places["[experiment]"] = de
            for attr, key in (("startTime", "start"), ("stopTime", "stop")):
                if de.get(attr) is not None:
                    try:
                        out["experiment"][key] = float(de.get(attr))
                    except ValueError:
                        problems.append(f"{at(de)}ssd:DefaultExperiment: {attr} {de.get(attr)!r}: expected a number")
        # inside DefaultExperiment (what we write) or at the root (what we wrote before)
        for ann in (*root.iterfind("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation", NS),
                    *root.iterfind("ssd:Annotations/ssc:Annotation", NS)):
            if ann.get("type") == ANNOTATION_TYPE:
                e = ann.find("armcosim:Experiment", NS)
                if e is not None and e.get("stepSize"):
                    try:
                        out["experiment"]["step"] = float(e.get("stepSize"))
                    except ValueError:
                        problems.append(f"{at(e)}armcosim:Experiment: stepSize {e.get('stepSize')!r}: expected "
                                        "a number")
                    places["[experiment].step"] = e
                if e is not None and e.get("algorithm"):
                    out["experiment"]["algorithm"] = e.get("algorithm")
                    places["[experiment].algorithm"] = e
    if problems:
        raise ScenarioError(str(path), problems)
    out["lines"] = {place: src.of[el] for place, el in places.items() if el in src.of}
    return out


def ssp_key_lines(path: str | os.PathLike) -> dict[str, str]:
    """``{place: "N of FILE"}`` for the scenario document of an SSP (see :func:`load_ssp`),
    what :class:`~armcosim.scenario.toml.Checker` and ``resolve`` put in their messages as
    ``case.ssp: line 31 of SystemStructure.ssd: [components.plant].parameters.m_b: ...``;
    ``{}`` if the archive cannot be read (its problems are reported where it is loaded)."""
    try:
        return load_ssp(path)["lines"]
    except (ScenarioError, OSError):
        return {}


def _check_units(data: dict, fmu_dir: Path, path: Path) -> None:
    """Parameters whose SSV unit differs from the FMU's are an error (no conversion here)."""
    from fmpy import read_model_description
    problems = []
    lines = data.get("lines") or {}

    def at(cname: str, pname: str) -> str:
        return _prefix(lines.get(f"[components.{cname}].parameters.{pname}"))

    for cname, comp in data["components"].items():
        md = read_model_description(str(fmu_dir / comp["source"]))
        units = {v.name: (v.unit or (v.declaredType.unit if v.declaredType else None))
                 for v in md.modelVariables}
        for pname, (_, unit) in comp["parameters"].items():
            if unit and pname in units and units[pname] and unit != units[pname]:
                problems.append(f"{at(cname, pname)}ssd:Component {cname!r}: parameter {pname} in {unit!r}, "
                                f"but the FMU's unit "
                                f"is {units[pname]!r}; expected the same unit (no conversion is done)")
    if problems:
        raise ScenarioError(str(path), problems)


def _default_step(data: dict, fmu_dir: Path) -> float | None:
    from fmpy import read_model_description
    steps = []
    for comp in data["components"].values():
        de = read_model_description(str(fmu_dir / comp["source"])).defaultExperiment
        if de is not None and de.stepSize:
            steps.append(float(de.stepSize))
    return min(steps) if steps else None


def scenario_document_from_ssp(path: str | os.PathLike, *, extract_to: str | os.PathLike | None = None
                               ) -> tuple[dict, Path]:
    """An SSP archive as a scenario document (the dict a scenario TOML parses to).

    The FMUs are extracted to ``extract_to`` (default: a new temporary folder that the
    caller owns); component ``fmu`` entries are paths relative to that folder, which is
    returned as ``fmu_dir`` (pass it as ``fmu_path=[fmu_dir]``).

    The experiment's step size comes from the armcosim annotation, else the smallest
    ``DefaultExperiment/@stepSize`` of the FMUs; the algorithm from the annotation, else
    ``"jacobi"``.

    Returns
    -------
    (dict, pathlib.Path)
        ``{"description", "components": {name: {"fmu", "parameters"}}, "connections":
        [{"from", "to"}], "experiment": {"start", "stop", "step", "algorithm"}}`` and
        ``fmu_dir``.

    Raises
    ------
    ScenarioError
    """
    path = Path(path)
    data = load_ssp(path)
    if extract_to is None:
        fmu_dir = make_extraction_dir("armcosim-ssp-")       # removed at exit and on SIGTERM
    else:
        fmu_dir = Path(extract_to)
        fmu_dir.mkdir(parents=True, exist_ok=True)
        if any(fmu_dir.iterdir()):
            raise ScenarioError(str(path), [f"extraction folder {fmu_dir} is not empty; expected a new "
                                            "or empty folder"])
    try:
        with open_archive(path, what="SSP") as z:
            z.extract(fmu_dir, sorted({comp["source"] for comp in data["components"].values()}))
        for comp in data["components"].values():
            check_fmu(fmu_dir / comp["source"])            # before fmpy reads its modelDescription
        _check_units(data, fmu_dir, path)
        return _document(data, fmu_dir, path), fmu_dir
    except BaseException:
        if extract_to is None:
            remove_extraction_dir(fmu_dir)
        else:
            shutil.rmtree(fmu_dir, ignore_errors=True)
        raise


def _document(data: dict, fmu_dir: Path, path: Path) -> dict:
    exp = dict(data["experiment"])
    if "step" not in exp:
        step = _default_step(data, fmu_dir)
        if step is not None:
            exp["step"] = step
    exp.setdefault("start", 0.0)
    exp.setdefault("algorithm", "jacobi")
    doc = {"description": data["description"] or f"SSP {path.name}",
           "components": {name: {"fmu": comp["source"],
                                 "parameters": {k: v for k, (v, _) in comp["parameters"].items()}}
                          for name, comp in data["components"].items()},
           "connections": [{"from": a, "to": b} for a, b in data["connections"]],
           "experiment": exp}
    if not all(math.isfinite(x) for x in (exp.get("start", 0.0), exp.get("stop", 0.0))):
        raise ScenarioError(str(path), ["ssd:DefaultExperiment: start and stop must be finite"])
    return doc
