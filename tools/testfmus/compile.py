"""Compile one C test FMU with gcc against fmpy's FMI headers and zip it (the step both
:mod:`.cosim` and :mod:`.kinds` share)."""
from __future__ import annotations

import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

#: the C sources of the test FMUs (and the header they share)
C_DIR = Path(__file__).resolve().parent / "c"


def fmi_headers() -> Path:
    """fmpy's FMI 2.0 and 3.0 headers (``fmpy/c-code``)."""
    import fmpy
    return Path(fmpy.__file__).parent / "c-code"


def gcc_available() -> bool:
    return shutil.which("gcc") is not None


def compile_fmu(fmu: Path, *, source: str, identifier: str, model_description: str, platform_dir: str,
                flags: tuple[str, ...], what: str) -> Path:
    """Compile ``C_DIR/source`` (``flags`` before the include path) into
    ``binaries/<platform_dir>/<identifier>.so`` and write ``fmu`` with ``model_description``
    and the source (and every header of ``C_DIR``) under ``sources/``. ``what`` names the FMU
    in gcc's error."""
    from fmpy import sharedLibraryExtension

    with tempfile.TemporaryDirectory() as tmp:
        lib = Path(tmp) / f"{identifier}{sharedLibraryExtension}"
        cmd = ["gcc", "-shared", "-fPIC", *flags, f"-I{fmi_headers()}", f"-I{C_DIR}",
               str(C_DIR / source), "-o", str(lib), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode:
            raise RuntimeError(f"gcc failed for {what}: {proc.stderr}")
        with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", model_description)
            zf.write(lib, f"binaries/{platform_dir}/{lib.name}")
            zf.write(C_DIR / source, f"sources/{source}")
            for header in sorted(C_DIR.glob("*.h")):
                zf.write(header, f"sources/{header.name}")
    return fmu
