"""modelDescription.xml pieces shared by the Python and the C FMU builders.

:func:`complete_pythonfmu` rewrites what pythonfmu writes (no units, no output
dependencies, no InitialUnknowns) from a slave's declarations
(``DeclaringSlave.fmu_meta``); :func:`finish` gives any description a GUID that is a
hash of its interface (so it changes only when the interface changes) and pretty-prints it.
"""
from __future__ import annotations

import hashlib
import uuid
from xml.dom import minidom
from xml.etree import ElementTree as ET

#: SI base-unit exponents (kg, m, s, A, K, mol, cd, rad) of every unit the FMUs use.
UNITS = {
    "1": {}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "s": {"s": 1},
    "1/s": {"s": -1}, "1/s2": {"s": -2}, "kg": {"kg": 1}, "kg.m": {"kg": 1, "m": 1},
    "kg.m2": {"kg": 1, "m": 2}, "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1}, "N.s/m": {"kg": 1, "s": -1},
    "kg/s2": {"kg": 1, "s": -2}, "N/m": {"kg": 1, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3},
    "N.s": {"kg": 1, "m": 1, "s": -1}, "N.m.s": {"kg": 1, "m": 2, "s": -1},
}
#: The DefaultExperiment of every FMU: Fotouhi's 4π s manoeuvre at 1 ms.
DEFAULT_EXPERIMENT = {"startTime": "0.0", "stopTime": "12.566370614359172", "stepSize": "0.001"}


class BuildError(RuntimeError):
    """A slave's declarations or a build step are wrong (the message names the variable)."""


def unit_definitions(units) -> ET.Element:
    """A ``<UnitDefinitions>`` element for the unit names ``units`` (sorted)."""
    node = ET.Element("UnitDefinitions")
    for unit in sorted(units):
        if unit not in UNITS:
            raise BuildError(f"unit {unit!r} is not in fmubuild.model_description.UNITS")
        u = ET.SubElement(node, "Unit", name=unit)
        ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in UNITS[unit].items()})
    return node


def finish(root: ET.Element) -> tuple[bytes, str]:
    """Set ``root``'s GUID to a hash of everything else in it; returns (pretty xml, guid)."""
    root.set("guid", "")
    digest = hashlib.sha256(ET.tostring(root)).hexdigest()
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"
    root.set("guid", guid)
    for el in root.iter():
        if el.text is not None and not el.text.strip():
            el.text = None
        if el.tail is not None and not el.tail.strip():
            el.tail = None
    return minidom.parseString(ET.tostring(root)).toprettyxml(indent="  ", encoding="UTF-8"), guid


def complete_pythonfmu(xml_bytes: bytes, meta: dict) -> tuple[bytes, str]:
    """Complete pythonfmu's modelDescription from the slave's ``fmu_meta``; returns (xml, guid)."""
    root = ET.fromstring(xml_bytes)
    root.attrib.pop("generationDateAndTime", None)
    variables = root.find("ModelVariables")
    svs = list(variables)
    index_of = {sv.get("name"): i + 1 for i, sv in enumerate(svs)}
    used_units = set()
    for sv in svs:
        name = sv.get("name")
        info = meta.get(name)
        if info is None:
            raise BuildError(f"variable {name} has no declaration (use DeclaringSlave)")
        if not sv.get("description"):
            raise BuildError(f"variable {name} has no description")
        type_node = sv[0]
        if type_node.tag == "Real":
            unit = info["unit"] or "1"
            if unit not in UNITS:
                raise BuildError(f"variable {name}: unit {unit!r} is not in UNITS")
            type_node.set("unit", unit)
            used_units.add(unit)
        for key in ("min", "max"):
            if info[key] is not None and type_node.tag in ("Real", "Integer"):
                type_node.set(key, repr(float(info[key])) if type_node.tag == "Real" else str(int(info[key])))
        if sv.get("causality") == "output" and type_node.tag == "Real" and "start" in type_node.attrib:
            del type_node.attrib["start"]      # outputs are 'calculated': no start value allowed
        if sv.get("causality") == "output":
            sv.attrib.pop("initial", None)
    # UnitDefinitions go right after CoSimulation (FMI 2.0 element order)
    cs_pos = list(root).index(root.find("CoSimulation"))
    root.insert(cs_pos + 1, unit_definitions(used_units))
    if root.find("DefaultExperiment") is None:
        ms_pos = list(root).index(variables)
        root.insert(ms_pos, ET.Element("DefaultExperiment", DEFAULT_EXPERIMENT))
    # ModelStructure: Outputs with their true dependencies, InitialUnknowns
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = [sv for sv in svs if sv.get("causality") == "output"]
    params = [index_of[sv.get("name")] for sv in svs if sv.get("causality") == "parameter"]
    if outputs:
        out_node = ET.SubElement(structure, "Outputs")
        init_node = ET.SubElement(structure, "InitialUnknowns")
        for sv in outputs:
            name = sv.get("name")
            deps = meta[name]["depends"] or ()
            for d in deps:
                if d not in index_of:
                    raise BuildError(f"output {name} depends on unknown variable {d}")
            dep_idx = sorted(index_of[d] for d in deps)
            attrs = {"index": str(index_of[name]), "dependencies": " ".join(map(str, dep_idx))}
            if dep_idx:
                attrs["dependenciesKind"] = " ".join("dependent" for _ in dep_idx)
            ET.SubElement(out_node, "Unknown", attrs)
            init_inputs = meta[name].get("initial_depends", deps)
            init_deps = sorted({index_of[d] for d in init_inputs} | set(params))
            ET.SubElement(init_node, "Unknown", {
                "index": str(index_of[name]), "dependencies": " ".join(map(str, init_deps))})
    return finish(root)
