#!/usr/bin/env python3
"""Build the hand-written C FMUs (``fmus/c/``) into ``build/fmus/`` (or ``--out DIR``).

``TwoLinkArmC.fmu`` is the FMI 2.0 co-simulation twin of the pythonfmu plant
``TwoLinkArm.fmu`` (``fmus/arm_plant_fmu.py``): the same variable names, value references,
causalities, units, parameters, start values and integrator, written in C
(``fmus/c/two_link_arm.c``). It is compiled with gcc against the FMI 2.0 headers that fmpy
ships (``fmpy/c-code``) into ``binaries/linux64`` and also carries its C sources in
``sources/`` (listed under ``<SourceFiles>``), so it is a source FMU that other tools can
compile for their platform.

The modelDescription is written from :data:`VARIABLES` below, in the form ``build_fmus.py``
gives the pythonfmu FMUs (UnitDefinitions, units, complete ModelStructure, a
DefaultExperiment); the GUID is a hash of the interface and compiled into the binary
(``model_guid.h``), and the archive is repacked with sorted entries and fixed timestamps.

Usage: ``python3 build_c_fmus.py [--out DIR] [--no-validate]``; from Python,
``build_c_fmus(out_dir) -> list[Path]``.
"""
from __future__ import annotations

import argparse
import hashlib
import importlib.util
import io
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parent
C_SOURCES = ROOT / "fmus" / "c"
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
          # no fused multiply-add: keeps every operation rounded as Python rounds it
          "-ffp-contract=off", "-Wall", "-Wextra", "-Werror")


def _build_fmus_module():
    """The sibling ``build_fmus.py`` (for its UNITS, DEFAULT_EXPERIMENT and zip settings)."""
    if "build_fmus" in sys.modules:
        return sys.modules["build_fmus"]
    spec = importlib.util.spec_from_file_location("build_fmus", ROOT / "build_fmus.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["build_fmus"] = module
    spec.loader.exec_module(module)
    return module


# (name, causality, variability, type, start, unit, min, description); the value reference is
# the position in this list and must equal the enum in two_link_arm.c (and the pythonfmu plant).
_P, _I, _O = "parameter", "input", "output"
VARIABLES = (
    ("l1", _P, "fixed", "Real", 1.0, "m", 0.0, "length of the shoulder link"),
    ("l2", _P, "fixed", "Real", 1.0, "m", 0.0, "length of the elbow link"),
    ("lc1", _P, "fixed", "Real", 0.5, "m", 0.0, "centre of mass of the shoulder link from its joint"),
    ("lc2", _P, "fixed", "Real", 0.5, "m", 0.0, "centre of mass of the elbow link from its joint"),
    ("m1", _P, "tunable", "Real", 0.0, "kg", 0.0, "mass of the shoulder link (tunable)"),
    ("m2", _P, "tunable", "Real", 0.0, "kg", 0.0, "mass of the elbow link (tunable)"),
    ("I1", _P, "tunable", "Real", 0.0, "kg.m2", 0.0,
     "inertia of the shoulder link about its centre of mass (tunable)"),
    ("I2", _P, "tunable", "Real", 0.0, "kg.m2", 0.0,
     "inertia of the elbow link about its centre of mass (tunable)"),
    ("m_a", _P, "tunable", "Real", 4.0, "kg", 0.0, "point mass at the elbow joint (tunable)"),
    ("m_b", _P, "tunable", "Real", 2.0, "kg", 0.0, "payload: point mass at the tip (tunable)"),
    ("g", _P, "fixed", "Real", 9.81, "m/s2", None, "gravitational acceleration (along -z)"),
    ("fv[1]", _P, "tunable", "Real", 0.0, "N.m.s/rad", 0.0, "viscous friction coefficient of joint 1"),
    ("fv[2]", _P, "tunable", "Real", 0.0, "N.m.s/rad", 0.0, "viscous friction coefficient of joint 2"),
    ("fc[1]", _P, "tunable", "Real", 0.0, "N.m", 0.0, "Coulomb friction torque of joint 1"),
    ("fc[2]", _P, "tunable", "Real", 0.0, "N.m", 0.0, "Coulomb friction torque of joint 2"),
    ("phi0[1]", _P, "fixed", "Real", 0.0, "rad", None, "initial angle of joint 1"),
    ("phi0[2]", _P, "fixed", "Real", 0.0, "rad", None, "initial angle of joint 2"),
    ("dphi0[1]", _P, "fixed", "Real", 0.0, "rad/s", None, "initial angular velocity of joint 1"),
    ("dphi0[2]", _P, "fixed", "Real", 0.0, "rad/s", None, "initial angular velocity of joint 2"),
    ("n_substeps", _P, "fixed", "Integer", 1, None, 1, "RK4 sub-steps per communication step"),
    ("tau[1]", _I, "continuous", "Real", 0.0, "N.m", None, "torque of the motor at joint 1"),
    ("tau[2]", _I, "continuous", "Real", 0.0, "N.m", None, "torque of the motor at joint 2"),
    ("phi[1]", _O, "continuous", "Real", None, "rad", None,
     "angle of joint 1 (joint 1 from the y axis, joint 2 relative to link 1)"),
    ("phi[2]", _O, "continuous", "Real", None, "rad", None,
     "angle of joint 2 (joint 1 from the y axis, joint 2 relative to link 1)"),
    ("dphi[1]", _O, "continuous", "Real", None, "rad/s", None, "angular velocity of joint 1"),
    ("dphi[2]", _O, "continuous", "Real", None, "rad/s", None, "angular velocity of joint 2"),
    ("ddphi[1]", _O, "continuous", "Real", None, "rad/s2", None,
     "angular acceleration of joint 1 at the current torque input"),
    ("ddphi[2]", _O, "continuous", "Real", None, "rad/s2", None,
     "angular acceleration of joint 2 at the current torque input"),
    ("ddphi_lag[1]", _O, "continuous", "Real", None, "rad/s2", None,
     "angular acceleration of joint 1 under the torque of the last step"),
    ("ddphi_lag[2]", _O, "continuous", "Real", None, "rad/s2", None,
     "angular acceleration of joint 2 under the torque of the last step"),
    ("tip_y", _O, "continuous", "Real", None, "m", None, "tip position, y"),
    ("tip_z", _O, "continuous", "Real", None, "m", None, "tip position, z (up)"),
    ("energy", _O, "continuous", "Real", None, "J", None,
     "kinetic plus potential energy (potential zero at z = 0)"),
)
#: Direct feedthrough (output -> inputs it depends on at the same instant).
FEEDTHROUGH = {"ddphi[1]": ("tau[1]", "tau[2]"), "ddphi[2]": ("tau[1]", "tau[2]")}
#: During initialisation ``ddphi_lag`` is evaluated at the initial state and torque input.
INITIAL_EXTRA = {"ddphi_lag[1]": ("tau[1]", "tau[2]"), "ddphi_lag[2]": ("tau[1]", "tau[2]")}


class CModel:
    """One C FMU: model identifier, C sources, variables and structure."""

    def __init__(self, identifier, sources, variables, feedthrough, initial_extra, description):
        self.identifier = identifier
        self.sources = tuple(sources)
        self.variables = variables
        self.feedthrough = feedthrough
        self.initial_extra = initial_extra
        self.description = description


MODELS = (
    CModel("TwoLinkArmC", ("two_link_arm.c",), VARIABLES, FEEDTHROUGH, INITIAL_EXTRA,
           "Two-link rigid manipulator, Fotouhi et al. 1999 eq. (2) and Appendix 2 (hand-written C)"),
)


def model_description(model: CModel) -> tuple[bytes, str]:
    """The modelDescription.xml of ``model`` and its GUID (a hash of the interface)."""
    bf = _build_fmus_module()
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": model.identifier, "guid": "",
        "description": model.description, "author": "armcosim",
        "generationTool": "armcosim build_c_fmus.py", "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model.identifier, "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false"})
    files = ET.SubElement(cs, "SourceFiles")
    for src in model.sources:
        ET.SubElement(files, "File", name=src)
    used_units = sorted({v[5] for v in model.variables if v[3] == "Real"})
    units = ET.SubElement(root, "UnitDefinitions")
    for unit in used_units:
        u = ET.SubElement(units, "Unit", name=unit)
        ET.SubElement(u, "BaseUnit", {k: str(e) for k, e in bf.UNITS[unit].items()})
    cats = ET.SubElement(root, "LogCategories")
    for name, desc in (("logStatusWarning", "Log messages with fmi2Warning status."),
                       ("logStatusDiscard", "Log messages with fmi2Discard status."),
                       ("logStatusError", "Log messages with fmi2Error status."),
                       ("logStatusFatal", "Log messages with fmi2Fatal status."),
                       ("logAll", "Log all messages.")):
        ET.SubElement(cats, "Category", name=name, description=desc)
    ET.SubElement(root, "DefaultExperiment", bf.DEFAULT_EXPERIMENT)
    mv = ET.SubElement(root, "ModelVariables")
    index = {}
    for vr, (name, caus, var, typ, start, unit, vmin, desc) in enumerate(model.variables):
        index[name] = vr + 1
        sv = ET.SubElement(mv, "ScalarVariable", {
            "name": name, "valueReference": str(vr), "description": desc,
            "causality": caus, "variability": var})
        attrs = {}
        if start is not None:
            attrs["start"] = repr(float(start)) if typ == "Real" else str(int(start))
        if typ == "Real":
            attrs["unit"] = unit
        if vmin is not None:
            attrs["min"] = repr(float(vmin)) if typ == "Real" else str(int(vmin))
        ET.SubElement(sv, typ, attrs)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    inits = ET.SubElement(ms, "InitialUnknowns")
    params = [index[v[0]] for v in model.variables if v[1] == _P]
    for v in model.variables:
        if v[1] != _O:
            continue
        deps = sorted(index[d] for d in model.feedthrough.get(v[0], ()))
        attrs = {"index": str(index[v[0]]), "dependencies": " ".join(map(str, deps))}
        if deps:
            attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
        ET.SubElement(outs, "Unknown", attrs)
        init = sorted(set(params) | set(deps)
                      | {index[d] for d in model.initial_extra.get(v[0], ())})
        ET.SubElement(inits, "Unknown", {"index": str(index[v[0]]),
                                         "dependencies": " ".join(map(str, init))})
    digest = hashlib.sha256(ET.tostring(root)).hexdigest()
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"
    root.set("guid", guid)
    xml = minidom.parseString(ET.tostring(root)).toprettyxml(indent="  ", encoding="UTF-8")
    return xml, guid


def fmi_headers() -> Path:
    """The folder of the FMI 2.0 C headers that the installed fmpy ships."""
    import fmpy
    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise FileNotFoundError(f"build_c_fmus: no fmi2Functions.h in {path} (is fmpy installed?)")
    return path


def guid_header(guid: str) -> bytes:
    return (f"/* generated by build_c_fmus.py: a hash of the modelDescription interface */\n"
            f'#define MODEL_GUID "{guid}"\n').encode()


def compile_binary(model: CModel, guid: str, work: Path, *, cc: str = "gcc") -> bytes:
    """Compile ``model`` into a linux64 shared library; returns its bytes."""
    inc = work / "include"
    inc.mkdir(parents=True, exist_ok=True)
    (inc / "model_guid.h").write_bytes(guid_header(guid))
    out = work / f"{model.identifier}.so"
    cmd = [cc, *CFLAGS, f"-I{fmi_headers()}", f"-I{inc}",
           *(str(C_SOURCES / s) for s in model.sources), "-o", str(out), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"build_c_fmus: {model.identifier}: compiler failed "
                           f"({' '.join(cmd)}):\n{proc.stderr}")
    return out.read_bytes()


def pack(dest: Path, entries: dict[str, bytes]) -> None:
    """Write ``entries`` to ``dest`` with sorted names and fixed timestamps."""
    bf = _build_fmus_module()
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, bf.FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            z.writestr(info, entries[name])
    dest.write_bytes(buf.getvalue())


def build_one(model: CModel, out_dir: Path) -> Path:
    xml, guid = model_description(model)
    with tempfile.TemporaryDirectory(prefix="armcosim_cbuild_") as tmp:
        binary = compile_binary(model, guid, Path(tmp))
    entries = {"modelDescription.xml": xml,
               f"binaries/linux64/{model.identifier}.so": binary,
               "sources/model_guid.h": guid_header(guid)}
    for src in model.sources:
        entries[f"sources/{src}"] = (C_SOURCES / src).read_bytes()
    dest = out_dir / f"{model.identifier}.fmu"
    pack(dest, entries)
    return dest


def build_c_fmus(out_dir, *, validate: bool = True) -> list[Path]:
    """Build every C FMU into ``out_dir``; returns their paths.

    Raises ``RuntimeError`` if gcc fails or (with ``validate``) fmpy's validation finds
    problems in a modelDescription.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    built = [build_one(m, out_dir) for m in MODELS]
    if validate:
        from fmpy.validation import validate_fmu
        problems = [f"{p.name}: {msg}" for p in built for msg in validate_fmu(str(p))]
        if problems:
            raise RuntimeError("build_c_fmus: fmpy validate found problems:\n"
                               + "\n".join(f"  - {m}" for m in problems))
    return built


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "fmus", help="output folder")
    ap.add_argument("--no-validate", action="store_true", help="skip fmpy's validation")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    try:
        built = build_c_fmus(args.out, validate=not args.no_validate)
    except RuntimeError as exc:
        print(exc, file=sys.stderr)
        return 1
    if not args.quiet:
        for p in built:
            print(f"built {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
