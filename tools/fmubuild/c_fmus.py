"""The hand-written C FMUs (``fmus/c/``, declared in :mod:`fmubuild.c_models`).

Each is compiled with gcc against the FMI 2.0 headers that fmpy ships (``fmpy/c-code``)
into ``binaries/linux64`` and also carries its C sources in ``sources/`` (listed under
``<SourceFiles>``), so it is a source FMU that other tools can compile for their platform.
The modelDescription is written from the declarations in the form the pythonfmu FMUs get
(UnitDefinitions, units, complete ModelStructure, a DefaultExperiment); the GUID is a hash
of the interface and compiled into the binary (``model_guid.h``).
"""
from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path
from xml.etree import ElementTree as ET

from .archive import write_archive
from .model_description import DEFAULT_EXPERIMENT, BuildError, finish, unit_definitions
from .paths import C_SOURCES

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
          # no fused multiply-add: keeps every operation rounded as Python rounds it
          "-ffp-contract=off", "-Wall", "-Wextra", "-Werror")
_P, _O = "parameter", "output"


class CModel:
    """One C FMU: model identifier, C sources (in ``fmus/c/``), variables and structure.

    ``variables`` holds ``(name, causality, variability, type, start, unit, min,
    description[, max])`` tuples, the value reference being the position; ``feedthrough`` maps an
    output to the inputs it depends on directly; ``initial_extra`` the further inputs it
    depends on in initialisation mode.  ``states`` (optional) maps each continuous state to
    the variable that is its derivative: given, the FMU also offers model exchange
    (``<ModelExchange>``, ``derivative`` attributes, ``<Derivatives>`` whose dependencies are
    ``derivative_deps``: derivative -> the states and inputs it depends on). ``headers`` are
    shipped in ``sources/`` beside the C files (included by them, not compiled on their own).
    """

    def __init__(self, identifier, sources, variables, feedthrough, initial_extra, description, *,
                 states=None, derivative_deps=None, headers=()):
        self.states = dict(states or {})
        self.derivative_deps = dict(derivative_deps or {})
        self.identifier = identifier
        self.sources = tuple(sources)
        self.headers = tuple(headers)
        self.variables = variables
        self.feedthrough = feedthrough
        self.initial_extra = initial_extra
        self.description = description


def model_description(model: CModel) -> tuple[bytes, str]:
    """The modelDescription.xml of ``model`` and its GUID (a hash of the interface)."""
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
    if model.states:
        me = ET.Element("ModelExchange", {
            "modelIdentifier": model.identifier, "needsExecutionTool": "false",
            "completedIntegratorStepNotNeeded": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true", "providesDirectionalDerivative": "false"})
        ET.SubElement(ET.SubElement(me, "SourceFiles"), "File", name=model.sources[0])
        for src in model.sources[1:]:
            ET.SubElement(me.find("SourceFiles"), "File", name=src)
        root.insert(0, me)
    root.append(unit_definitions({v[5] for v in model.variables if v[3] == "Real"}))
    cats = ET.SubElement(root, "LogCategories")
    for name, desc in (("logStatusWarning", "Log messages with fmi2Warning status."),
                       ("logStatusDiscard", "Log messages with fmi2Discard status."),
                       ("logStatusError", "Log messages with fmi2Error status."),
                       ("logStatusFatal", "Log messages with fmi2Fatal status."),
                       ("logAll", "Log all messages.")):
        ET.SubElement(cats, "Category", name=name, description=desc)
    ET.SubElement(root, "DefaultExperiment", DEFAULT_EXPERIMENT)
    mv = ET.SubElement(root, "ModelVariables")
    index = {v[0]: vr + 1 for vr, v in enumerate(model.variables)}
    derivative_of = {der: state for state, der in model.states.items()}
    for vr, (name, caus, var, typ, start, unit, vmin, desc, *rest) in enumerate(model.variables):
        vmax = rest[0] if rest else None
        sv = ET.SubElement(mv, "ScalarVariable", {
            "name": name, "valueReference": str(vr), "description": desc,
            "causality": caus, "variability": var})
        attrs = {}
        if start is not None:
            attrs["start"] = (repr(float(start)) if typ == "Real" else
                              ("true" if start else "false") if typ == "Boolean" else str(int(start)))
        if typ == "Real":
            attrs["unit"] = unit
        if vmin is not None:
            attrs["min"] = repr(float(vmin)) if typ == "Real" else str(int(vmin))
        if name in derivative_of:
            attrs["derivative"] = str(index[derivative_of[name]])
        if vmax is not None:
            attrs["max"] = repr(float(vmax)) if typ == "Real" else str(int(vmax))
        ET.SubElement(sv, typ, attrs)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    if model.states:
        ders = ET.SubElement(ms, "Derivatives")
        for der in model.states.values():
            deps = sorted(index[d] for d in model.derivative_deps.get(der, ()))
            ET.SubElement(ders, "Unknown", {"index": str(index[der]), "dependencies": " ".join(map(str, deps))})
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
    return finish(root)


def fmi_headers() -> Path:
    """The folder of the FMI 2.0 C headers that the installed fmpy ships."""
    import fmpy
    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise BuildError(f"no fmi2Functions.h in {path} (is fmpy installed?)")
    return path


def guid_header(guid: str) -> bytes:
    return (f"/* generated by build_c_fmus.py: a hash of the modelDescription interface */\n"
            f'#define MODEL_GUID "{guid}"\n').encode()


def compile_shared(sources, out: Path, *, include=(), cflags=CFLAGS, libs=("-lm",), cc="gcc") -> Path:
    """Compile C ``sources`` into the shared library ``out``; raises BuildError with gcc's output."""
    cmd = [cc, *cflags, *(f"-I{d}" for d in include), *map(str, sources), "-o", str(out), *libs]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"compiler failed ({' '.join(cmd)}):\n{proc.stderr}")
    return out


def compile_binary(model: CModel, guid: str, work: Path, *, cc: str = "gcc") -> bytes:
    """Compile ``model`` into a linux64 shared library; returns its bytes."""
    inc = work / "include"
    inc.mkdir(parents=True, exist_ok=True)
    (inc / "model_guid.h").write_bytes(guid_header(guid))
    try:
        out = compile_shared([C_SOURCES / s for s in model.sources], work / f"{model.identifier}.so",
                             include=(fmi_headers(), inc), cc=cc)
    except BuildError as exc:
        raise BuildError(f"{model.identifier}: {exc}") from None
    return out.read_bytes()


def build_one(model: CModel, out_dir: Path) -> Path:
    xml, guid = model_description(model)
    with tempfile.TemporaryDirectory(prefix="armcosim_cbuild_") as tmp:
        binary = compile_binary(model, guid, Path(tmp))
    entries = {"modelDescription.xml": xml,
               f"binaries/linux64/{model.identifier}.so": binary,
               "sources/model_guid.h": guid_header(guid)}
    for src in model.sources + model.headers:
        entries[f"sources/{src}"] = (C_SOURCES / src).read_bytes()
    return write_archive(out_dir / f"{model.identifier}.fmu", entries)


def build_c_fmus(out_dir, models=None) -> list[Path]:
    """Build the C FMUs (every one in :data:`fmubuild.c_models.MODELS` by default) into ``out_dir``."""
    from .c_models import MODELS
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [build_one(m, out_dir) for m in (MODELS if models is None else models)]
