"""Build the tiny C FMUs of ``c/cosim_models.c`` into .fmu files (gcc + fmpy's FMI headers).

Used by the master's test session (``tests/master/conftest.py``), the sweep's crash tests and
``benchmarks/bench_master_overhead.py``.
"""
from __future__ import annotations

import uuid
from pathlib import Path
from xml.sax.saxutils import quoteattr

from .compile import compile_fmu

# name, vr, type, causality, variability, extra attributes, start
_VARS = {
    "gain": [
        ("u", 0, "Real", "input", "continuous", {}, "0"),
        ("y", 1, "Real", "output", "continuous", {"initial": "calculated"}, None),
        ("k", 2, "Real", "parameter", "tunable", {"initial": "exact", "min": "-100", "max": "100"}, "1"),
        ("bypass", 3, "Boolean", "input", "discrete", {}, "false"),
    ],
    "integrator": [
        ("u", 0, "Real", "input", "continuous", {}, "0"),
        ("y", 1, "Real", "output", "continuous", {"initial": "calculated"}, None),
        ("x0", 2, "Real", "parameter", "fixed", {"initial": "exact"}, "0"),
        ("warn_time", 3, "Real", "parameter", "fixed", {"initial": "exact"}, "1e300"),
    ],
    "source": [
        ("y", 0, "Real", "output", "continuous", {"initial": "calculated"}, None),
        ("offset", 1, "Real", "parameter", "tunable", {"initial": "exact"}, "0"),
        ("slope", 2, "Real", "parameter", "tunable", {"initial": "exact"}, "1"),
        ("fail_time", 3, "Real", "parameter", "fixed", {"initial": "exact"}, "1e300"),
        ("nan_time", 4, "Real", "parameter", "fixed", {"initial": "exact"}, "1e300"),
        ("steps", 5, "Integer", "output", "discrete", {"initial": "calculated"}, None),
        ("odd", 6, "Boolean", "output", "discrete", {"initial": "calculated"}, None),
        ("enabled", 7, "Boolean", "parameter", "fixed", {"initial": "exact"}, "true"),
        ("mode", 8, "Integer", "parameter", "fixed", {"initial": "exact", "min": "0", "max": "10"}, "0"),
    ],
}
_VARS["func"] = [
    ("u", 0, "Real", "input", "continuous", {}, "0"),
    ("y", 1, "Real", "output", "continuous", {"initial": "calculated"}, None),
    ("a", 2, "Real", "parameter", "tunable", {"initial": "exact"}, "1"),
    ("b", 3, "Real", "parameter", "tunable", {"initial": "exact"}, "0"),
    ("c", 4, "Real", "parameter", "tunable", {"initial": "exact"}, "0"),
]
# "monitor": the source's binary with its y declared a local variable "level" (recordable, never
# exchanged): level = offset + slope t, NaN from nan_time on -- a non-finite record-only value
_VARS["monitor"] = [("level", 0, "Real", "local", "continuous", {"initial": "calculated"}, None)] + _VARS["source"][1:]
# output -> names of the inputs it depends on (None: leave the attribute out)
_DEPS = {"gain": {"y": ["u", "bypass"]}, "integrator": {"y": []},
         "source": {"y": [], "steps": [], "odd": []}, "monitor": {"steps": [], "odd": []},
         "func": {"y": ["u"]}}
_DEFINE = {"gain": "MODEL_GAIN", "integrator": "MODEL_INTEGRATOR", "source": "MODEL_SOURCE", "monitor": "MODEL_SOURCE",
           "func": "MODEL_FUNC"}


def model_description(kind: str, name: str, *, units: dict[str, str] | None = None,
                      declare_dependencies: bool = True, state: bool = False) -> str:
    units = units or {}
    vars_ = _VARS[kind]
    index = {v[0]: i + 1 for i, v in enumerate(vars_)}
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{{{uuid.uuid5(uuid.NAMESPACE_URL, name)}}}"'
        ' generationTool="armcosim tests (gcc)" variableNamingConvention="structured" numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"'
        + (' canGetAndSetFMUstate="true"' if state else '') + '/>',
        '  <LogCategories><Category name="logAll"/><Category name="logStatusError"/></LogCategories>',
        '  <ModelVariables>',
    ]
    for vname, vr, typ, caus, var, extra, start in vars_:
        attrs = {"name": vname, "valueReference": str(vr), "causality": caus, "variability": var}
        if "initial" in extra:
            attrs["initial"] = extra["initial"]
        a = " ".join(f"{k}={quoteattr(v)}" for k, v in attrs.items())
        t = {k: v for k, v in extra.items() if k in ("min", "max")}
        if start is not None:
            t["start"] = start
        if vname in units and typ == "Real":
            t["unit"] = units[vname]
        ta = " ".join(f"{k}={quoteattr(v)}" for k, v in t.items())
        lines.append(f'    <ScalarVariable {a}><{typ} {ta}/></ScalarVariable>')
    lines.append('  </ModelVariables>')
    lines.append('  <ModelStructure>')
    outs = [v for v in vars_ if v[3] == "output"]
    for section in ("Outputs", "InitialUnknowns"):
        lines.append(f'    <{section}>')
        for v in outs:
            deps = _DEPS[kind].get(v[0])
            if declare_dependencies and deps is not None:
                d = " ".join(str(index[x]) for x in deps)
                lines.append(f'      <Unknown index="{index[v[0]]}" dependencies="{d}"/>')
            else:
                lines.append(f'      <Unknown index="{index[v[0]]}"/>')
        lines.append(f'    </{section}>')
    lines.append('  </ModelStructure>')
    lines.append('</fmiModelDescription>')
    return "\n".join(lines) + "\n"


def build_c_fmu(kind: str, out_dir: str | Path, *, name: str | None = None, units: dict[str, str] | None = None,
                declare_dependencies: bool = True, state: bool = False) -> Path:
    """Compile ``kind`` ("gain", "integrator", "source", "monitor", "func") into ``out_dir/NAME.fmu``
    (``state``: declare canGetAndSetFMUstate, which every binary implements)."""
    from fmpy import platform

    name = name or {"gain": "CGain", "integrator": "CIntegrator", "source": "CSource", "monitor": "CMonitor",
                    "func": "CFunc"}[kind]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return compile_fmu(out_dir / f"{name}.fmu", source="cosim_models.c", identifier=name,
                       model_description=model_description(kind, name, units=units,
                                                        declare_dependencies=declare_dependencies, state=state),
                       platform_dir=platform, flags=("-O2", "-std=c99", f"-D{_DEFINE[kind]}"), what=name)
