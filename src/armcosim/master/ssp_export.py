"""Write a scenario, resolved against its FMUs, as an SSP 1.0 archive (``armcosim export-ssp``).

The archive holds ``SystemStructure.ssd`` and the FMUs under ``resources/`` (see
:mod:`armcosim.scenario.ssp`, which reads it back, for what the SSD contains); entries are
written in a fixed order with fixed timestamps, so the same scenario gives the same bytes.
It lives in the master because it needs the resolved :class:`~armcosim.master.System`
(units, types and causalities from the modelDescriptions).
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

from ..archive import open_archive, zip_bytes
from ..errors import ScenarioError
from ..scenario.ssp import ANNOTATION_TYPE, FMU_MIME, format_value, qname

__all__ = ["FMPY_PARAMETERS", "build_ssd", "export_ssp"]

#: Every component's parameters in one SSV with "component.variable" names, bound to nothing: what
#: ``fmpy.ssp.simulation.simulate_ssp(path, parameter_set=read_ssv(path, FMPY_PARAMETERS))`` applies.
FMPY_PARAMETERS = "resources/parameters.system.ssv"      # a dot: no component (letters, digits, _ -) has it


def _unit_definitions(fmu_paths: Sequence[Path]) -> dict[str, dict[str, str]]:
    """name -> BaseUnit attributes, from the FMUs' UnitDefinitions."""
    units: dict[str, dict[str, str]] = {}
    for path in fmu_paths:
        with open_archive(path, what="FMU") as z:
            root = ET.fromstring(z.read_text("modelDescription.xml"))
        for u in root.iterfind("UnitDefinitions/Unit"):
            base = u.find("BaseUnit")
            attrs = {} if base is None else {k: v for k, v in base.attrib.items()
                                            if k not in ("factor", "offset")}
            units.setdefault(u.get("name"), attrs)
    return units


def build_ssd(system, *, fmu_names: dict[str, str], ssv: bool = False,
              parameter_set: str = "initialValues", omsimulator: bool = True) -> tuple[bytes, dict[str, bytes]]:
    """The ``SystemStructure.ssd`` of a resolved :class:`~armcosim.master.System`.

    Parameters
    ----------
    system : armcosim.master.System
    fmu_names : dict
        Component name -> file name of its FMU inside ``resources/``.
    ssv : bool
        Write the parameters to ``resources/<component>.ssv`` instead of inline.
    parameter_set : str
        Name of every component's ``ssv:ParameterSet``. Ecos applies only the sets named by
        ``ecos simulate --parameterSet NAME`` (``EcosSimulation.init(parameter_set=NAME)``), so
        all components use one name.
    omsimulator : bool
        Write OMSimulator's ``org.openmodelica`` fixed-step master annotation on the system
        (default True: without it OMSimulator aborts on import).

    Returns
    -------
    (bytes, dict)
        The SSD and the extra archive entries (the SSV files, and :data:`FMPY_PARAMETERS`).
    """
    sc = system.scenario
    exp = system.experiment
    name = Path(getattr(sc, "path", None) or "system").stem
    extra: dict[str, bytes] = {}
    root = ET.Element(qname("ssd", "SystemStructureDescription"), {"version": "1.0", "name": name})
    desc = getattr(sc, "description", None)
    sysel = ET.SubElement(root, qname("ssd", "System"), {"name": name, **({"description": desc} if desc else {})})
    elements = ET.SubElement(sysel, qname("ssd", "Elements"))
    used_units = set()
    links = tuple(system.links) + tuple(getattr(system, "string_links", ()))
    connected = {lk.source for lk in links} | {lk.target for lk in links}
    for info in system.components:
        comp = ET.SubElement(elements, qname("ssd", "Component"), {
            "name": info.name, "type": FMU_MIME, "source": f"resources/{fmu_names[info.name]}"})
        conns = ET.SubElement(comp, qname("ssd", "Connectors"))
        bound = {v.name: (v, value) for v, value, _ in info.start_values}
        for v in info.variables.values():
            # an input neither connected nor given a value is left out: fmpy's simulate_ssp (0.3.32,
            # ssd.get_connections) wires such a connector to the source of the connection it found last
            if v.causality == "output" or v.name in bound or (info.name, v.name) in connected:
                kind = v.causality if v.causality in ("input", "output", "parameter",
                                                      "calculatedParameter") else "unspecified"
                c = ET.SubElement(conns, qname("ssd", "Connector"), {"name": v.name, "kind": kind})
                t = ET.SubElement(c, qname("ssc", v.type if v.type != "Enumeration" else "Integer"))
                if v.type == "Real" and v.unit:
                    t.set("unit", v.unit)
                    used_units.add(v.unit)
        if bound:
            pset = ET.Element(qname("ssv", "ParameterSet"), {"version": "1.0", "name": parameter_set})
            params = ET.SubElement(pset, qname("ssv", "Parameters"))
            for vname, (v, value) in bound.items():
                p = ET.SubElement(params, qname("ssv", "Parameter"), {"name": vname})
                attrs = {"value": format_value(float(value) if v.type == "Real" else value)}
                if v.type == "Real" and v.unit:
                    attrs["unit"] = v.unit
                ET.SubElement(p, qname("ssv", v.type if v.type != "Enumeration" else "Integer"), attrs)
            bindings = ET.SubElement(comp, qname("ssd", "ParameterBindings"))
            if ssv:
                entry = f"resources/{info.name}.ssv"
                extra[entry] = _pretty(pset)
                ET.SubElement(bindings, qname("ssd", "ParameterBinding"),
                              {"type": "application/x-ssp-parameter-set", "source": entry})
            else:
                b = ET.SubElement(bindings, qname("ssd", "ParameterBinding"))
                ET.SubElement(b, qname("ssd", "ParameterValues")).append(pset)
    connections = ET.SubElement(sysel, qname("ssd", "Connections"))
    for lk in links:
        ET.SubElement(connections, qname("ssd", "Connection"), {
            "startElement": lk.source[0], "startConnector": lk.source[1],
            "endElement": lk.target[0], "endConnector": lk.target[1]})
    defs = _unit_definitions([c.fmu_path for c in system.components])
    units = ET.SubElement(root, qname("ssd", "Units")) if used_units else None    # the schema wants one Unit at least
    for u in sorted(used_units):
        ue = ET.SubElement(units, qname("ssc", "Unit"), {"name": u})
        ET.SubElement(ue, qname("ssc", "BaseUnit"), defs.get(u, {}))
    # our step and algorithm inside DefaultExperiment, where SSP 1.0 allows annotations
    # (OMSimulator rejects a root-level ssd:Annotations as "wrong xml schema detected")
    de = ET.SubElement(root, qname("ssd", "DefaultExperiment"),
                       {"startTime": repr(float(exp.start)), "stopTime": repr(float(exp.stop))})
    ann = ET.SubElement(ET.SubElement(de, qname("ssd", "Annotations")), qname("ssc", "Annotation"),
                        {"type": ANNOTATION_TYPE})
    ET.SubElement(ann, qname("armcosim", "Experiment"),
                  {"stepSize": repr(float(exp.step)), "algorithm": system.algorithm.name})
    if omsimulator:
        # OMSimulator learns the system's type only from this (without it: "[NewSystem] internal
        # error", then an uncaught std::logic_error): a weakly coupled system stepped by its
        # fixed-step master at our step. SSP 1.0 allows vendor annotations on a system; fmpy's
        # schema validation, Ecos and our reader accept it.
        oms = ET.SubElement(ET.SubElement(sysel, qname("ssd", "Annotations")), qname("ssc", "Annotation"),
                            {"type": "org.openmodelica"})
        info = ET.SubElement(ET.SubElement(oms, qname("oms", "Annotations")), qname("oms", "SimulationInformation"))
        ET.SubElement(info, qname("oms", "FixedStepMaster"), {"description": "oms-ma", "stepSize": repr(float(exp.step))})
    # fmpy's simulate_ssp applies only the parameter set it is given (never an SSP's bindings), with
    # names "component.variable": the same values once more, bound to nothing, for
    # simulate_ssp(path, parameter_set=read_ssv(path, "resources/parameters.system.ssv"))
    pset = ET.Element(qname("ssv", "ParameterSet"), {"version": "1.0", "name": parameter_set})
    params = ET.SubElement(pset, qname("ssv", "Parameters"))
    for info in system.components:
        for v, value, _ in info.start_values:
            p = ET.SubElement(params, qname("ssv", "Parameter"), {"name": f"{info.name}.{v.name}"})
            attrs = {"value": format_value(float(value) if v.type == "Real" else value)}
            if v.type == "Real" and v.unit:
                attrs["unit"] = v.unit
            ET.SubElement(p, qname("ssv", v.type if v.type != "Enumeration" else "Integer"), attrs)
    extra[FMPY_PARAMETERS] = _pretty(pset)
    return _pretty(root), extra


def _pretty(element: ET.Element) -> bytes:
    return minidom.parseString(ET.tostring(element)).toprettyxml(indent="  ", encoding="UTF-8")


def export_ssp(scenario_path: str | os.PathLike, out_path: str | os.PathLike, *,
               fmu_path: Sequence[str | os.PathLike] | None = None, ssv: bool = False,
               parameter_set: str = "initialValues", omsimulator: bool = True) -> Path:
    """Write the scenario as an SSP 1.0 archive with its FMUs inside.

    Parameters
    ----------
    scenario_path : path-like
        A scenario TOML (validated and resolved by the master first).
    out_path : path-like
        The ``.ssp`` file to write (its folder must exist).
    fmu_path : sequence of path-like, optional
        Extra folders to look for the FMUs in (as for :func:`armcosim.run_scenario`).
    ssv : bool
        Put each component's parameters in ``resources/<component>.ssv`` instead of inline.
    omsimulator : bool
        Write the ``org.openmodelica`` fixed-step master annotation OMSimulator needs (default True;
        False leaves it out).
    parameter_set : str
        Name of the parameter sets (see :func:`build_ssd`): run it in Ecos with
        ``ecos simulate --path system.ssp --parameterSet initialValues --stepSize 0.001``.

    Returns
    -------
    pathlib.Path
        ``out_path``.

    Raises
    ------
    ScenarioError
        If the scenario is invalid, or has timed events (SSP 1.0 cannot hold them).
    """
    from . import check_scenario

    system = check_scenario(scenario_path, fmu_path=fmu_path)
    if system.events:
        raise ScenarioError(str(scenario_path), [
            f"[[events]] at t = {ev.time} s ({ev.origin}): SSP 1.0 has no timed events; "
            "export a scenario without events" for ev in system.events])
    fmu_names: dict[str, str] = {}
    files: dict[str, Path] = {}
    for info in system.components:
        fname = info.fmu_path.name
        if fname in files and files[fname].resolve() != info.fmu_path.resolve():
            fname = f"{info.name}_{fname}"
        files[fname] = info.fmu_path
        fmu_names[info.name] = fname
    ssd, extra = build_ssd(system, fmu_names=fmu_names, ssv=ssv, parameter_set=parameter_set,
                           omsimulator=omsimulator)
    entries = {"SystemStructure.ssd": ssd, **extra}
    for fname, path in files.items():
        entries[f"resources/{fname}"] = Path(path).read_bytes()
    from ..outputs import OutputError, atomic_write

    out = Path(out_path)
    if out.is_dir():
        raise OutputError(out, "is a folder; -o expects the .ssp file to write")
    if not out.parent.is_dir():
        raise OutputError(out, f"cannot write the file: no such folder {out.parent}")
    atomic_write(out, zip_bytes(entries))      # one line for a read-only folder or a full disk
    return out
