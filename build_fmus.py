#!/usr/bin/env python3
"""Build every armcosim FMU into ``build/fmus/`` (or ``--out DIR``).

Each ``fmus/*_fmu.py`` pythonfmu slave is exported with pythonfmu 0.7, with the equations
package ``src/armcosim/models`` bundled into the FMU as ``armcosim_models`` (so an FMU
needs only a Python 3 with numpy at run time, never this repository), and
``fmus/armcosim_fmu_support.py`` beside it.

pythonfmu writes a modelDescription without units, output dependencies or
InitialUnknowns; this script rewrites it from the slave's declarations
(``DeclaringSlave.fmu_meta``): UnitDefinitions, unit/min/max on every Real, ModelStructure
with true Outputs dependencies and InitialUnknowns, a DefaultExperiment, and a GUID that
is a hash of the interface (so it changes only when the interface changes). The archive is
written with sorted entries and fixed timestamps, so two builds of the same sources are
byte-identical.

Usage: ``python3 build_fmus.py [--out DIR] [--only NAME ...] [--no-validate]``
"""
from __future__ import annotations

import argparse
import hashlib
import importlib
import io
import shutil
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parent
FMU_SOURCES = ROOT / "fmus"
MODELS = ROOT / "src" / "armcosim" / "models"
SUPPORT = FMU_SOURCES / "armcosim_fmu_support.py"
BUNDLED_MODELS_NAME = "armcosim_models"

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
DEFAULT_EXPERIMENT = {"startTime": "0.0", "stopTime": "12.566370614359172", "stepSize": "0.001"}
MODEL_OPTIONS = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True,
                 "canHandleVariableCommunicationStepSize": True}
FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def slave_sources(only=None) -> list[Path]:
    """The slave scripts to build: ``fmus/*_fmu.py`` (optionally only the given stems/models)."""
    scripts = sorted(FMU_SOURCES.glob("*_fmu.py"))
    if only:
        scripts = [s for s in scripts if s.stem in only or s.stem.removesuffix("_fmu") in only
                   or _class_name_guess(s) in only]
    return scripts


def _class_name_guess(script: Path) -> str:
    for line in script.read_text().splitlines():
        if line.startswith("class ") and "(" in line:
            return line[6:line.index("(")].strip()
    return ""


def stage_models(tmp: Path) -> Path:
    """Copy the equations package to ``tmp/armcosim_models`` (its imports are relative)."""
    dest = tmp / BUNDLED_MODELS_NAME
    shutil.copytree(MODELS, dest, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return dest


def slave_metadata(script: Path, class_name: str) -> tuple[dict, str, str]:
    """Instantiate the slave once to read its declarations (``fmu_meta``)."""
    module = importlib.import_module(script.stem)
    cls = getattr(module, class_name)
    inst = cls(instance_name="metadata", resources=str(script.parent))
    return inst.fmu_meta, getattr(cls, "description", "") or "", getattr(cls, "author", "") or ""


def rewrite_model_description(xml_bytes: bytes, meta: dict) -> tuple[bytes, str]:
    """Complete pythonfmu's modelDescription; returns (xml, guid)."""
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
            raise SystemExit(f"build_fmus: variable {name} has no declaration (use DeclaringSlave)")
        if not sv.get("description"):
            raise SystemExit(f"build_fmus: variable {name} has no description")
        type_node = sv[0]
        if type_node.tag == "Real":
            unit = info["unit"] or "1"
            if unit not in UNITS:
                raise SystemExit(f"build_fmus: variable {name}: unit {unit!r} is not in UNITS")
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
    unit_defs = ET.Element("UnitDefinitions")
    for unit in sorted(used_units):
        u = ET.SubElement(unit_defs, "Unit", name=unit)
        exps = UNITS[unit]
        if exps:
            ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in exps.items()})
        else:
            ET.SubElement(u, "BaseUnit")
    cs_pos = list(root).index(root.find("CoSimulation"))
    root.insert(cs_pos + 1, unit_defs)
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
                    raise SystemExit(f"build_fmus: output {name} depends on unknown variable {d}")
            dep_idx = sorted(index_of[d] for d in deps)
            attrs = {"index": str(index_of[name]), "dependencies": " ".join(map(str, dep_idx))}
            if dep_idx:
                attrs["dependenciesKind"] = " ".join("dependent" for _ in dep_idx)
            ET.SubElement(out_node, "Unknown", attrs)
            init_inputs = meta[name].get("initial_depends", deps)
            init_deps = sorted({index_of[d] for d in init_inputs} | set(params))
            ET.SubElement(init_node, "Unknown", {
                "index": str(index_of[name]), "dependencies": " ".join(map(str, init_deps))})
    # GUID from the interface: everything but the guid itself
    root.set("guid", "")
    digest = hashlib.sha256(ET.tostring(root)).hexdigest()
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"
    root.set("guid", guid)
    for el in root.iter():
        if el.text is not None and not el.text.strip():
            el.text = None
        if el.tail is not None and not el.tail.strip():
            el.tail = None
    pretty = minidom.parseString(ET.tostring(root)).toprettyxml(indent="  ", encoding="UTF-8")
    return pretty, guid


def repack(src: Path, dest: Path, model_description: bytes) -> None:
    """Write ``dest`` with sorted entries, fixed timestamps and the new modelDescription."""
    with zipfile.ZipFile(src) as zin:
        entries = {n: zin.read(n) for n in zin.namelist() if not n.endswith("/")}
    entries["modelDescription.xml"] = model_description
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zout:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            zout.writestr(info, entries[name])
    dest.write_bytes(buf.getvalue())


def build_one(script: Path, out_dir: Path, staged_models: Path, work: Path) -> Path:
    import pythonfmu
    from pythonfmu.builder import FmuBuilder, get_model_class

    if not (Path(pythonfmu.__file__).parent / "resources" / "binaries").is_dir():
        raise SystemExit(f"build_fmus: the pythonfmu imported here ({pythonfmu.__file__}) is the copy bundled "
                         "inside an FMU, without the binaries an FMU needs (a pythonfmu FMU ran in this "
                         "process); run build_fmus.py in a fresh interpreter")

    cls = get_model_class(script)
    meta, _, _ = slave_metadata(script, cls.__name__)
    raw_dir = work / ("raw_" + script.stem)
    raw = FmuBuilder.build_FMU(script, dest=raw_dir, project_files=[staged_models, SUPPORT],
                               **MODEL_OPTIONS)
    with zipfile.ZipFile(raw) as z:
        md = z.read("modelDescription.xml")
    new_md, guid = rewrite_model_description(md, meta)
    dest = out_dir / raw.name
    repack(raw, dest, new_md)
    return dest


def validate(path: Path) -> list[str]:
    from fmpy.validation import validate_fmu
    return list(validate_fmu(str(path)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "fmus", help="output folder")
    ap.add_argument("--only", nargs="*", help="build only these slaves (file stem or class name)")
    ap.add_argument("--no-validate", action="store_true", help="skip fmpy's validation")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    scripts = slave_sources(args.only)
    if not scripts:
        print("build_fmus: no slave matched", file=sys.stderr)
        return 2
    failures = 0
    with tempfile.TemporaryDirectory(prefix="armcosim_build_") as tmp:
        tmp = Path(tmp)
        staged = stage_models(tmp)
        sys.path[:0] = [str(tmp), str(FMU_SOURCES)]
        try:
            for script in scripts:
                fmu = build_one(script, args.out, staged, tmp)
                problems = [] if args.no_validate else validate(fmu)
                if problems:
                    failures += 1
                    print(f"build_fmus: {fmu.name}: fmpy validate found problems:", file=sys.stderr)
                    for p in problems:
                        print(f"  - {p}", file=sys.stderr)
                elif not args.quiet:
                    print(f"built {fmu.relative_to(args.out.parent) if fmu.is_relative_to(args.out.parent) else fmu}")
        finally:
            del sys.path[:2]
            # the build imported the slaves and the staged models; drop them so a host process
            # that also runs the FMUs loads each FMU's own bundled copy, not these
            for name in list(sys.modules):
                if (name == BUNDLED_MODELS_NAME or name.startswith(BUNDLED_MODELS_NAME + ".")
                        or name == SUPPORT.stem or name in {s.stem for s in scripts}):
                    del sys.modules[name]
    if not args.only or "TwoLinkArmC" in args.only:
        # the hand-written C plant (fmus/c/), built with gcc against fmpy's FMI headers
        sys.path.insert(0, str(ROOT))
        try:
            import build_c_fmus
        finally:
            sys.path.remove(str(ROOT))
        try:
            for fmu in build_c_fmus.build_c_fmus(args.out, validate=not args.no_validate):
                if not args.quiet:
                    print(f"built {fmu}")
        except RuntimeError as exc:
            failures += 1
            print(f"build_fmus: C FMUs: {exc}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
