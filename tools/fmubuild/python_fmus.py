"""The pythonfmu FMUs: every ``fmus/*_fmu.py`` slave exported with pythonfmu 0.7.

The equations package ``src/armcosim/models`` is bundled into each FMU as
``armcosim_models`` and ``fmus/armcosim_fmu_support.py`` beside it, so an FMU needs only a
Python 3 with numpy at run time, never this repository. pythonfmu's modelDescription is
completed from the slave's declarations (:func:`fmubuild.model_description.complete_pythonfmu`)
and the archive rewritten deterministically.
"""
from __future__ import annotations

import importlib
import shutil
import sys
import tempfile
from pathlib import Path

from .archive import read_entries, write_archive
from .model_description import BuildError, complete_pythonfmu
from .paths import FMU_SOURCES, MODELS, SUPPORT

BUNDLED_MODELS_NAME = "armcosim_models"
MODEL_OPTIONS = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True,
                 "canHandleVariableCommunicationStepSize": True}


def slave_sources(only=None) -> list[Path]:
    """The slave scripts to build: ``fmus/*_fmu.py`` (optionally only the given stems/models)."""
    scripts = sorted(FMU_SOURCES.glob("*_fmu.py"))
    if only:
        scripts = [s for s in scripts if s.stem in only or s.stem.removesuffix("_fmu") in only
                   or class_name_guess(s) in only]
    return scripts


def class_name_guess(script: Path) -> str:
    """The first class defined in ``script`` (the model name, without importing it)."""
    for line in script.read_text().splitlines():
        if line.startswith("class ") and "(" in line:
            return line[6:line.index("(")].strip()
    return ""


def _check_pythonfmu():
    import pythonfmu
    if not (Path(pythonfmu.__file__).parent / "resources" / "binaries").is_dir():
        raise BuildError(f"the pythonfmu imported here ({pythonfmu.__file__}) is the copy bundled "
                         "inside an FMU, without the binaries an FMU needs (a pythonfmu FMU ran in "
                         "this process); build in a fresh interpreter")


def _slave_metadata(script: Path, class_name: str) -> dict:
    """Instantiate the slave once to read its declarations (``fmu_meta``)."""
    module = importlib.import_module(script.stem)
    inst = getattr(module, class_name)(instance_name="metadata", resources=str(script.parent))
    return inst.fmu_meta


def build_one(script: Path, out_dir: Path, staged_models: Path, work: Path) -> Path:
    """Export ``script`` with pythonfmu into ``out_dir``; returns the FMU's path."""
    from pythonfmu.builder import FmuBuilder, get_model_class

    cls = get_model_class(script)
    meta = _slave_metadata(script, cls.__name__)
    raw = FmuBuilder.build_FMU(script, dest=work / ("raw_" + script.stem),
                               project_files=[staged_models, SUPPORT], **MODEL_OPTIONS)
    entries = read_entries(raw)
    try:
        entries["modelDescription.xml"], _ = complete_pythonfmu(entries["modelDescription.xml"], meta)
    except BuildError as exc:
        raise BuildError(f"{script.name}: {exc}") from None
    return write_archive(out_dir / raw.name, entries)


def build_python_fmus(out_dir: Path, only=None) -> list[Path]:
    """Build the slaves (all, or those named in ``only``) into ``out_dir``; returns the FMUs."""
    _check_pythonfmu()
    scripts = slave_sources(only)
    built = []
    with tempfile.TemporaryDirectory(prefix="armcosim_build_") as tmp:
        tmp = Path(tmp)
        staged = tmp / BUNDLED_MODELS_NAME
        shutil.copytree(MODELS, staged, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        sys.path[:0] = [str(tmp), str(FMU_SOURCES)]
        try:
            for script in scripts:
                built.append(build_one(script, out_dir, staged, tmp))
        finally:
            del sys.path[:2]
            # the build imported the slaves and the staged models; drop them so a host process
            # that also runs the FMUs loads each FMU's own bundled copy, not these
            for name in list(sys.modules):
                if (name == BUNDLED_MODELS_NAME or name.startswith(BUNDLED_MODELS_NAME + ".")
                        or name == SUPPORT.stem or name in {s.stem for s in scripts}):
                    del sys.modules[name]
    return built
