"""The crafted files of issue 26's findings, each made by a function here (for the tests
beside it and for ``benchmarks/untrusted_validate.py``, which times ``armcosim validate``
on them). Each is small on disk and asks for far more than a real file does.
"""
from __future__ import annotations

import zipfile
from pathlib import Path

from testfmus.scenarios import source_into

SCENARIO = source_into("g", "CGain.fmu", stop=0.1, step=0.05)

_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="crafted"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="crafted">
    <ssd:Elements>
{components}
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.1"/>
</ssd:SystemStructureDescription>
"""


def _write_zip(path: Path, entries: dict[str, bytes], *, fmu_dir: Path | None = None,
               fmus: tuple[str, ...] = ()) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in entries.items():
            z.writestr(name, data)
        for n in fmus:
            z.write(fmu_dir / n, f"resources/{n}")
    return path


def deep_ssp(folder: Path, fmu_dir: Path, depth: int = 1500) -> Path:
    """An SSP whose component's FMU is nested ``depth`` folders deep (the finding: about 2000;
    extracting it made that many folders, which ``shutil.rmtree`` could not remove (it
    recursed past Python's limit), so every ``validate`` left the extraction folder behind)."""
    source = "d/" * depth + "CGain.fmu"
    comps = f'      <ssd:Component name="g" type="application/x-fmu-sharedlibrary" source="{source}"/>'
    ssd = _SSD.format(components=comps).replace('stopTime="0.1"/>', 'stopTime="0.1" stepSize="0.05"/>')
    return _write_zip(folder / "deep.ssp", {"SystemStructure.ssd": ssd.encode(),
                                            source: (fmu_dir / "CGain.fmu").read_bytes()})


def amplified_ssp(folder: Path, fmu_dir: Path, components: int = 2000, parameters: int = 20000) -> Path:
    """An SSP of ``components`` components all binding one SSV of ``parameters`` parameters:
    tens of kilobytes that ask for ``components * parameters`` parameter entries."""
    ssv = ['<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet version="1.0" name="p" '
           'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"><ssv:Parameters>']
    ssv += [f'<ssv:Parameter name="p{i}"><ssv:Real value="{i}"/></ssv:Parameter>' for i in range(parameters)]
    ssv.append("</ssv:Parameters></ssv:ParameterSet>")
    comps = "\n".join(
        f'      <ssd:Component name="g{i}" type="application/x-fmu-sharedlibrary" source="resources/CGain.fmu">'
        '<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"/></ssd:ParameterBindings></ssd:Component>'
        for i in range(components))
    return _write_zip(folder / "amplified.ssp", {"SystemStructure.ssd": _SSD.format(components=comps).encode(),
                                                 "p.ssv": "".join(ssv).encode()},
                      fmu_dir=fmu_dir, fmus=("CGain.fmu",))


def scenario_of(fmu: Path) -> Path:
    """``NAME.toml`` beside ``fmu``: one component ``g`` of that FMU (what ``validate`` reads)."""
    out = fmu.with_suffix(".toml")
    out.write_text(f'[components.g]\nfmu = "{fmu.name}"\n[experiment]\nstop = 0.1\nstep = 0.05\n')
    return out


def _fmu_with(folder: Path, fmu_dir: Path, name: str, model_description: str, *,
              binary: str | None = None) -> Path:
    """CGain.fmu with its modelDescription.xml replaced (and its library renamed ``binary``),
    and its scenario (returned)."""
    out = folder / name
    with zipfile.ZipFile(fmu_dir / "CGain.fmu") as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for info in src.infolist():
            if info.filename.endswith(".so") and binary:
                z.writestr(binary, src.read(info))
            elif info.filename != "modelDescription.xml":
                z.writestr(info, src.read(info))
        z.writestr("modelDescription.xml", model_description)
    return scenario_of(out)


def dimension_fmu(folder: Path, fmu_dir: Path, start: int = 1_000_000_000) -> Path:
    """An FMI 3.0 FMU declaring one Float64 array of ``start`` elements (a 1 kB modelDescription)."""
    md = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="dims" instantiationToken="{{00000000-0000-0000-0000-000000000000}}">
  <CoSimulation modelIdentifier="dims"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="y" valueReference="1" causality="output" variability="continuous" initial="exact" start="0">
      <Dimension start="{start}"/>
    </Float64>
  </ModelVariables>
  <ModelStructure><Output valueReference="1"/></ModelStructure>
</fmiModelDescription>
"""
    return _fmu_with(folder, fmu_dir, "dims.fmu", md, binary="binaries/x86_64-linux/dims.so")


def _cgain_md(fmu_dir: Path) -> str:
    with zipfile.ZipFile(fmu_dir / "CGain.fmu") as z:
        return z.read("modelDescription.xml").decode()


def wide_vr_fmu(folder: Path, fmu_dir: Path) -> Path:
    """CGain.fmu with its output's value reference set to 2**32 + its own (which a 32-bit
    ``fmi2ValueReference`` would silently truncate to the original)."""
    import re
    md = _cgain_md(fmu_dir)
    m = re.search(r'name="y"[^>]*valueReference="(\d+)"', md) or re.search(
        r'valueReference="(\d+)"[^>]*name="y"', md)
    vr = int(m.group(1))
    md = md.replace(m.group(0), m.group(0).replace(f'valueReference="{vr}"', f'valueReference="{vr + (1 << 32)}"'))
    return _fmu_with(folder, fmu_dir, "widevr.fmu", md)


def many_elements_fmu(folder: Path, fmu_dir: Path, n: int = 2_000_000) -> Path:
    """CGain.fmu with ``n`` empty elements added to its modelDescription (deflates to ~20 KB)."""
    md = _cgain_md(fmu_dir).replace("</fmiModelDescription>", "<Annotations>" + "<x/>" * n + "</Annotations>"
                                    "</fmiModelDescription>", 1)
    return _fmu_with(folder, fmu_dir, "elements.fmu", md)


def sparse_fmu(folder: Path, fmu_dir: Path, size: int = 3 << 30) -> Path:
    """A valid FMU (CGain) after a ``size``-byte hole: 3 GiB on paper, a few kB on disk.
    (A zip reader finds the archive from its end; the finding read the whole file to hash it.)"""
    out = folder / "sparse.fmu"
    data = (fmu_dir / "CGain.fmu").read_bytes()
    with open(out, "wb") as f:
        f.seek(size)
        f.write(data)
    return scenario_of(out)


def cubic_toml(folder: Path, fmu_dir: Path, spaces: int = 1200) -> Path:
    """A valid scenario whose ``[metadata]`` holds a nested array written over lines, one of
    them ``[`` + ``spaces`` spaces + ``1],``: the line-number regex backtracked at cubic cost."""
    for n in ("CSource.fmu", "CGain.fmu"):
        if not (folder / n).exists():
            (folder / n).write_bytes((fmu_dir / n).read_bytes())
    out = folder / "cubic.toml"
    out.write_text(SCENARIO + "\n[metadata]\nnested = [\n[" + " " * spaces + "1],\n]\n")
    return out


def huge_sweep_toml(folder: Path, fmu_dir: Path) -> Path:
    """A scenario whose ``[sweep]`` multiplies three 1000-value grids: 10**9 runs in 3 lines."""
    for n in ("CSource.fmu", "CGain.fmu"):
        if not (folder / n).exists():
            (folder / n).write_bytes((fmu_dir / n).read_bytes())
    out = folder / "sweep.toml"
    out.write_text(SCENARIO + '\n[sweep.vary]\n"g.k" = "0:1:n=1000"\n"src.offset" = "0:1:n=1000"\n'
                   '"src.slope" = "0:1:n=1000"\n')
    return out


#: name -> (maker, the command line after ``armcosim``, a word of the refusal)
VALIDATED = {
    "nested 1500 deep (SSP)": (deep_ssp, ["validate"], "folders deep"),
    "SSV bound 2000 times (SSP)": (amplified_ssp, ["validate"], "XML elements"),
    "Dimension start=1e9 (FMI 3.0)": (dimension_fmu, ["validate"], "ARMCOSIM_MAX_VARIABLES"),
    "valueReference 2**32+vr (FMU)": (wide_vr_fmu, ["validate"], "32 bits"),
    "2e6 XML elements (FMU)": (many_elements_fmu, ["validate"], "XML elements"),
    "sparse 3 GiB (FMU)": (sparse_fmu, ["validate"], "more than the limit"),
    "cubic line regex (TOML)": (cubic_toml, ["validate"], None),
    "10**9-run [sweep] (TOML, sweep --dry-run)": (huge_sweep_toml, ["sweep", "--dry-run", "--out", "o"], "more than the limit"),
}
