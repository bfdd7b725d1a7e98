"""The pythonfmu FMUs: every ``fmus/*_fmu.py`` slave exported with pythonfmu 0.7.

Each FMU bundles its Python helpers (the equations package ``src/armcosim/models`` and the
support modules of ``fmus/`` it imports: ``armcosim_fmu_support.py`` always, a shared slave
base such as ``coop_controller.py`` where used) under names private to it: the module names end in
:func:`bundle_digest`, a hash of everything bundled. The slave's imports are rewritten to
those names (:func:`private_source`) and pythonfmu loads a generated entry module that
imports all of them at instantiation. So any set of our FMUs, from one build or several,
runs in one interpreter in any order, and an FMU needs only a Python 3 with numpy at run
time, never this repository. pythonfmu's modelDescription is completed from the slave's
declarations (:func:`fmubuild.model_description.complete_pythonfmu`) and the archive
rewritten deterministically.
"""
from __future__ import annotations

import ast
import hashlib
import importlib
import re
import shutil
import sys
import tempfile
from pathlib import Path

from .archive import read_entries, write_archive
from .c_fmus import CFLAGS, compile_shared, fmi_headers
from .model_description import BuildError, complete_pythonfmu
from .paths import FMU_SOURCES, MODELS

#: The loader that is each FMU's binaries/linux64/<model>.so (see its header comment).
LOADER_SOURCE = Path(__file__).resolve().parent / "loader" / "pythonfmu_loader.c"
#: pythonfmu's own library, kept beside the loader under this name.
PYTHONFMU_LIBRARY = "libpythonfmu-export.so"
#: resources/<this>: the Python the FMU was built with (the loader's second choice).
PYTHON_RECORD = "armcosim_python.txt"
LOADER_CFLAGS = tuple(f for f in CFLAGS if f != "-std=c99") + ("-std=gnu99", "-Wno-format-truncation")
# the build's own answer to the loader's question (keep in step with QUERY in the loader)
_QUERY = """
import os, sys, sysconfig
c = sysconfig.get_config_var
names = [n for n in (c('INSTSONAME'), c('LDLIBRARY')) if n and '.so' in n]
dirs = [d for d in (c('LIBDIR'), os.path.join(sys.base_prefix, 'lib')) if d]
dirs += [os.path.join(d, c('MULTIARCH')) for d in dirs if c('MULTIARCH')]
lib = next((os.path.join(d, n) for d in dirs for n in names if os.path.isfile(os.path.join(d, n))), '')
import numpy
print(lib)
print(sys.base_prefix)
home = os.path.dirname(os.path.dirname(numpy.__file__))
print(':'.join(dict.fromkeys([home] + [p for p in sys.path if '-packages' in p and os.path.isdir(p)])))
"""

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


def _slave_metadata(module_name: str, class_name: str, resources: Path) -> dict:
    """Instantiate the slave once to read its declarations (``fmu_meta``)."""
    module = importlib.import_module(module_name)
    inst = getattr(module, class_name)(instance_name="metadata", resources=str(resources))
    return inst.fmu_meta


def support_modules(script: Path) -> list[Path]:
    """The support modules of ``fmus/`` (any ``*.py`` there that is not a slave) that ``script``
    imports, directly or through each other, sorted by name."""
    available = {p.stem: p for p in FMU_SOURCES.glob("*.py") if not p.name.endswith("_fmu.py")}
    found, todo = {}, [script]
    while todo:
        path = todo.pop()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            for name in names:
                top = name.split(".")[0]
                if top in available and top not in found:
                    found[top] = available[top]
                    todo.append(available[top])
    return [found[k] for k in sorted(found)]


def bundle_digest(script: Path) -> str:
    """12 hex digits of a hash of everything bundled with ``script``'s FMU.

    The private module names of the FMU end in it: two FMUs share a module only when they
    bundle the same bytes (then sharing is harmless), and two builds whose equations
    differ never do.
    """
    import pythonfmu
    h = hashlib.sha256()
    files = [(f"models/{p.relative_to(MODELS).as_posix()}", p) for p in sorted(MODELS.rglob("*.py"))]
    files += [(f"support/{p.name}", p) for p in support_modules(script)] + [("slave", script)]
    h.update(f"pythonfmu {pythonfmu.__version__}\n".encode())
    for name, path in files:
        data = path.read_bytes()
        h.update(f"{name} {len(data)}\n".encode())
        h.update(data)
    return h.hexdigest()[:12]


_MODEL_RULES = (
    (re.compile(r"^(\s*from\s+)armcosim_models((?:\.\w+)*\s+import\b)", re.M), BUNDLED_MODELS_NAME),
    (re.compile(r"^(\s*import\s+)armcosim_models((?:\.\w+)+\s+as\b)", re.M), BUNDLED_MODELS_NAME),
)


def private_source(source: str, digest: str, where: str, support=()) -> str:
    """``source`` with its imports of the bundled helpers (the models package and the support
    modules named in ``support``) renamed to this build's private names."""
    rules = _MODEL_RULES + tuple(
        (re.compile(rf"^(\s*from\s+){re.escape(name)}(\s+import\b)", re.M), name) for name in support)
    private = {BUNDLED_MODELS_NAME, *support}
    for pattern, name in rules:
        source = pattern.sub(lambda m, n=name: f"{m.group(1)}{n}_{digest}{m.group(2)}", source)
    for node in ast.walk(ast.parse(source)):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                 else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
        for n in names:
            if n.split(".")[0] in private:
                raise BuildError(f"{where} line {node.lineno}: write the import of {n} as "
                                 f"'from {n} import ...' (the bundled helpers get private names)")
    return source


_ENTRY = '''"""Entry module of the {model} FMU (generated by armcosim's tools/fmubuild).

pythonfmu loads the module named in resources/slavemodule.txt: this one. It imports every
Python module bundled with this FMU, under names private to this build (suffix {digest}),
at once at instantiation, so that FMUs from other builds can share the interpreter and
nothing is imported later from an extraction folder the host may have deleted.
"""
import importlib as _importlib
import sys as _sys

if globals() is not locals():
    # pythonfmu 0.7 (findClass in PySlaveInstance.cpp) executes this file again at every
    # instantiation, in this module's namespace, and then Py_DECREFs the module dict that it
    # holds only as a borrowed reference (PyModule_GetDict): hand that reference back, or the
    # dict is freed under the module after enough instantiations.
    import ctypes as _ctypes
    _ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))
# pythonfmu inserts the resources folder in front of sys.path at every instantiation
_sys.path[:] = list(dict.fromkeys(_sys.path))
for _name in {modules!r}:
    _importlib.import_module(_name)
from {impl} import {model}  # noqa: E402,F401

__armcosim_impl__ = {impl!r}
'''


def stage(script: Path, class_name: str, work: Path) -> tuple[Path, list[Path]]:
    """Write ``script``'s FMU sources with private names into ``work``.

    Returns the entry module (what pythonfmu exports) and the project files beside it: the
    package ``armcosim_models_<digest>``, ``<stem>_impl_<digest>.py`` (the slave, its helper
    imports renamed) and each support module as ``<name>_<digest>.py`` (renamed alike).
    """
    digest = bundle_digest(script)
    work.mkdir(parents=True)
    models = work / f"{BUNDLED_MODELS_NAME}_{digest}"
    shutil.copytree(MODELS, models, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    support = support_modules(script)
    names = tuple(p.stem for p in support)
    bundled = []
    for path in support:
        out = work / f"{path.stem}_{digest}.py"
        out.write_text(private_source(path.read_text(), digest, path.name, names))
        bundled.append(out)
    impl = work / f"{script.stem}_impl_{digest}.py"
    impl.write_text(private_source(script.read_text(), digest, script.name, names))
    modules = [models.name] + sorted(
        ".".join((models.name, *p.relative_to(models).with_suffix("").parts))
        for p in models.rglob("*.py") if p.name != "__init__.py")
    modules += [p.stem for p in bundled] + [impl.stem]
    entry = work / f"{script.stem}_{digest}.py"
    entry.write_text(_ENTRY.format(model=class_name, digest=digest, modules=tuple(modules),
                                   impl=impl.stem))
    return entry, [models, impl, *bundled]


def compile_loader(work: Path) -> bytes:
    """The loader library (``tools/fmubuild/loader/pythonfmu_loader.c``), compiled with gcc."""
    out = work / "pythonfmu_loader.so"
    if not out.is_file():
        compile_shared(
            [LOADER_SOURCE], out, include=(fmi_headers(),),
            cflags=(*LOADER_CFLAGS, f'-DPYTHONFMU_LIBRARY="{PYTHONFMU_LIBRARY}"'),
            libs=("-ldl", "-lpthread"))
    return out.read_bytes()


def python_record() -> bytes:
    """``resources/armcosim_python.txt``: this interpreter's libpython, prefix and packages.

    Kept (issue 26) because on the build machine it is the only way a host with an empty
    environment (a C host, ``env -i ecos``) finds a Python with numpy: the system
    ``python3`` often has none. The loader trusts it only where no other user can change it
    (owned by root or the user, not writable by others), so on another machine a recreated
    build folder is refused. It shows the build's folders to whoever has the FMU:
    ``ARMCOSIM_FMU_RECORD_PYTHON=0`` at build time leaves the paths out (for FMUs you ship;
    the loader then uses ``$ARMCOSIM_FMU_PYTHON`` or ``python3`` on PATH).
    """
    import os
    import subprocess
    if os.environ.get("ARMCOSIM_FMU_RECORD_PYTHON", "").strip() == "0":
        lib = home = path = ""
    else:
        done = subprocess.run([sys.executable, "-I", "-c", _QUERY], capture_output=True, text=True)
        lib, home, path = (done.stdout.splitlines() + ["", "", ""])[:3] if done.returncode == 0 else ("", "", "")
    return ("# The Python 3 this FMU was built with: where the FMU's loader (binaries/linux64/<model>.so)\n"
            "# looks for an interpreter when the host has none, after $ARMCOSIM_FMU_PYTHON and before\n"
            "# python3 on PATH. Used only if the libpython exists and numpy is in one of the path folders.\n"
            f"libpython={lib}\nhome={home}\npath={path}\n").encode()


def with_loader(entries: dict, model: str, loader: bytes, record: bytes) -> dict:
    """``entries`` with the loader as the linux64 binary and pythonfmu's library beside it."""
    binary = f"binaries/linux64/{model}.so"
    if binary not in entries:
        raise BuildError(f"pythonfmu wrote no {binary}")
    entries[f"binaries/linux64/{PYTHONFMU_LIBRARY}"] = entries[binary]
    entries[binary] = loader
    entries[f"resources/{PYTHON_RECORD}"] = record
    return entries


def build_one(script: Path, out_dir: Path, work: Path) -> Path:
    """Export ``script`` with pythonfmu into ``out_dir``; returns the FMU's path."""
    from pythonfmu.builder import FmuBuilder

    class_name = class_name_guess(script)
    entry, project = stage(script, class_name, work / script.stem)
    sys.path.insert(0, str(entry.parent))
    staged_names = {entry.stem, project[0].name, *(p.stem for p in project[1:])}
    try:
        meta = _slave_metadata(entry.stem, class_name, entry.parent)
        raw = FmuBuilder.build_FMU(entry, dest=work / ("raw_" + script.stem),
                                   project_files=project, **MODEL_OPTIONS)
    finally:
        sys.path[:] = [p for p in sys.path if str(p) != str(entry.parent)]
        # drop what the build imported: the names are private to this build anyway, but a
        # process that also runs the FMU must import the FMU's own copy, complete
        for name in list(sys.modules):
            if name.split(".")[0] in staged_names:
                del sys.modules[name]
    entries = with_loader(read_entries(raw), raw.stem, compile_loader(work), python_record())
    try:
        entries["modelDescription.xml"], _ = complete_pythonfmu(entries["modelDescription.xml"], meta)
    except BuildError as exc:
        raise BuildError(f"{script.name}: {exc}") from None
    return write_archive(out_dir / raw.name, entries)


def build_python_fmus(out_dir: Path, only=None) -> list[Path]:
    """Build the slaves (all, or those named in ``only``) into ``out_dir``; returns the FMUs."""
    _check_pythonfmu()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="armcosim_build_") as tmp:
        return [build_one(script, out_dir, Path(tmp)) for script in slave_sources(only)]
