"""The environment a non-Python host needs to load pythonfmu FMUs (``armcosim host-env``).

A pythonfmu FMU is a small C++ library that embeds the Python interpreter but does not
link ``libpython`` (its ``Py*`` symbols are left undefined), then imports the slave and
numpy. Loaded by a host that is not Python itself (the ``ecos`` command line, libcosim's
``cosim``, OMSimulator, Simulink, Dymola), it therefore needs

``LD_PRELOAD``
    the interpreter's shared ``libpython`` (else ``undefined symbol: _Py_NoneStruct``);
``PYTHONHOME``
    the prefix of that interpreter (else the embedded Python cannot find its standard
    library, or finds another Python's);
``PYTHONPATH``
    the ``site-packages`` folder holding numpy (else ``No module named 'numpy'``; needed
    in particular when the interpreter is a virtual environment's, whose site-packages is
    not under ``PYTHONHOME``).

This module prints those three variables for the *running* interpreter::

    eval "$(armcosim host-env)"          # or: eval "$(python3 -m armcosim.cli host-env)"
    eval "$(armcosim host-env --ecos)"          # the same, plus what the ecos binary needs
    ecos simulate --path system.ssp --stopTime 12.566 --stepSize 0.001

Hosts that run in a Python process which already has libpython loaded (fmpy, ecospy,
libcosimpy, our master) need none of this; FMUs written in C (``TwoLinkArmC``) need it in
no host.

Ecos (the ``hosts`` extra: ecospy, and the ``tbb`` wheel) needs one more thing: both
ecospy's ``libecosc.so`` and the ``ecos`` binary link ``libtbb.so.12``, which the ``tbb``
wheel installs under ``<prefix>/lib``, a folder the dynamic loader does not search.
:func:`load_tbb` (or :func:`import_ecospy`) loads that library into the running process
before ecospy is imported, and :func:`ecos_environment` (``armcosim host-env --ecos``)
puts its folder on ``LD_LIBRARY_PATH`` and an executable copy of the ``ecos`` binary on
``PATH`` for a subprocess. libcosimpy's ``libcosimc.so`` links nothing outside the C and
C++ runtimes and needs neither.
"""
from __future__ import annotations

import ctypes
import importlib.metadata
import importlib.util
import json
import os
import shlex
import shutil
import stat
import sys
import sysconfig
from pathlib import Path

from ...errors import ArmCosimError

#: The variables :func:`host_environment` sets, in the order they are printed.
VARIABLES = ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")

#: The optional extra of ``pyproject.toml`` that brings the other hosts (ecospy, tbb, libcosimpy).
HOSTS_EXTRA = "hosts"


class HostEnvError(ArmCosimError, RuntimeError):
    """The running interpreter cannot be embedded by a foreign host (no shared libpython,
    no numpy)."""


def libpython_path() -> Path:
    """The shared ``libpython`` of the running interpreter.

    Looks in ``LIBDIR`` (and its multiarch subfolder) for ``INSTSONAME`` (for example
    ``libpython3.11.so.1.0``) and then ``LDLIBRARY``, as given by :mod:`sysconfig`.

    Raises
    ------
    HostEnvError
        If the interpreter has no shared libpython (built without ``--enable-shared``, or the
        library is not installed), naming every place looked in.
    """
    cfg = sysconfig.get_config_var
    names = [n for n in (cfg("INSTSONAME"), cfg("LDLIBRARY")) if n and ".so" in n]
    if not names:
        ver = f"{sys.version_info.major}.{sys.version_info.minor}"
        names = [f"libpython{ver}.so.1.0", f"libpython{ver}.so"]
    dirs = []
    for d in (cfg("LIBDIR"), os.path.join(sys.base_prefix, "lib")):
        if d:
            dirs.append(Path(d))
            if cfg("MULTIARCH"):
                dirs.append(Path(d) / cfg("MULTIARCH"))
    looked = []
    for d in dict.fromkeys(dirs):
        for n in names:
            candidate = d / n
            looked.append(str(candidate))
            if candidate.is_file():
                return candidate.resolve()
    shared = cfg("Py_ENABLE_SHARED")
    raise HostEnvError(
        f"no shared libpython for {sys.executable} (Py_ENABLE_SHARED = {shared}); looked for "
        f"{', '.join(looked)}. pythonfmu FMUs in a non-Python host need an interpreter built with "
        f"--enable-shared (or the distribution's libpython{sys.version_info.major}."
        f"{sys.version_info.minor} package)")


def numpy_site_packages() -> Path:
    """The folder from which the running interpreter imports numpy (without importing it)."""
    spec = importlib.util.find_spec("numpy")
    if spec is None or not spec.submodule_search_locations:
        raise HostEnvError(f"numpy is not importable from {sys.executable}; pythonfmu FMUs of "
                           f"armcosim need it: pip install numpy")
    return Path(list(spec.submodule_search_locations)[0]).resolve().parent


def python_home() -> str:
    """``PYTHONHOME`` of the running interpreter: ``prefix`` or ``prefix:exec_prefix``."""
    prefix, exec_prefix = sys.base_prefix, sys.base_exec_prefix
    return prefix if prefix == exec_prefix else f"{prefix}{os.pathsep}{exec_prefix}"


def host_environment() -> dict[str, str]:
    """The variables (:data:`VARIABLES`) a foreign host needs for our pythonfmu FMUs.

    Returns
    -------
    dict of str to str
        ``LD_PRELOAD``, ``PYTHONHOME`` and ``PYTHONPATH``, for the running interpreter.

    Raises
    ------
    HostEnvError
        If there is no shared libpython or numpy is not importable.
    """
    if sys.platform != "linux":
        raise HostEnvError(f"host-env knows the Linux loader only (this is {sys.platform}); on "
                           f"Windows put the folder of python3.dll on PATH and set PYTHONHOME")
    return {"LD_PRELOAD": str(libpython_path()), "PYTHONHOME": python_home(),
            "PYTHONPATH": str(numpy_site_packages())}


def environ_for_host(base: dict | None = None) -> dict[str, str]:
    """``base`` (default: ``os.environ``) with :func:`host_environment` applied, for
    ``subprocess.run(..., env=...)``."""
    env = dict(os.environ if base is None else base)
    env.update(host_environment())
    return env


def missing_extra(extra: str, what: str) -> str:
    """The one line that says ``what`` needs the optional ``extra`` and how to install it."""
    return f"{what} needs the '{extra}' extra: pip install 'armcosim[{extra}]' (or '.[{extra}]' in a clone)"


def tbb_library() -> Path:
    """``libtbb.so.12`` of the installed ``tbb`` distribution (the PyPI wheel).

    Found from the distribution's own file list (:func:`importlib.metadata.files`), so it
    works for any prefix (system, user, virtual environment).

    Raises
    ------
    HostEnvError
        If the ``tbb`` distribution is not installed or lists no ``libtbb.so.12``.
    """
    try:
        dist = importlib.metadata.distribution("tbb")
    except importlib.metadata.PackageNotFoundError:
        raise HostEnvError(missing_extra(HOSTS_EXTRA, "Ecos (libtbb.so.12 of the 'tbb' wheel)")) from None
    for f in dist.files or ():
        if f.name == "libtbb.so.12":
            path = Path(dist.locate_file(f)).resolve()
            if path.is_file():
                return path
    raise HostEnvError(f"the installed 'tbb' {dist.version} has no lib/libtbb.so.12 in its file list "
                       f"(RECORD); reinstall it: pip install --force-reinstall 'armcosim[{HOSTS_EXTRA}]'")


_loaded_tbb: Path | None = None


def load_tbb() -> Path:
    """Load the ``tbb`` wheel's ``libtbb.so.12`` into this process (``RTLD_GLOBAL``), once.

    Afterwards any library that links ``libtbb.so.12`` (ecospy's ``libecosc.so``) resolves it
    to the loaded copy, whatever ``LD_LIBRARY_PATH`` was at start-up. Call it before
    ``import ecospy`` (or use :func:`import_ecospy`). Returns the library's path.

    Raises
    ------
    HostEnvError
        As :func:`tbb_library`.
    """
    global _loaded_tbb
    if _loaded_tbb is None:
        path = tbb_library()
        ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
        _loaded_tbb = path
    return _loaded_tbb


def import_ecospy():
    """``import ecospy`` after :func:`load_tbb`; the module.

    Raises
    ------
    HostEnvError
        If ecospy or tbb is not installed (naming the ``hosts`` extra).
    """
    if importlib.util.find_spec("ecospy") is None:
        raise HostEnvError(missing_extra(HOSTS_EXTRA, "Ecos (ecospy)"))
    load_tbb()
    import ecospy
    return ecospy


def ecos_executable(folder: str | os.PathLike | None = None) -> Path:
    """An executable copy of the ``ecos`` binary shipped in the ecospy wheel.

    The wheel installs it without the execute bit, so it is copied to ``folder`` (default:
    ``$XDG_CACHE_HOME/armcosim/ecospy-<version>``, i.e. ``~/.cache/...``) and made executable
    there. An up-to-date copy is reused. The folder is made 0700, and refused (HostEnvError)
    when it exists but another user made it or others can open it: it goes first on PATH.
    """
    spec = importlib.util.find_spec("ecospy")
    if spec is None or not spec.origin:
        raise HostEnvError(missing_extra(HOSTS_EXTRA, "the ecos binary (ecospy)"))
    src = Path(spec.origin).parent / "binaries" / "ecos"
    if not src.is_file():
        raise HostEnvError(f"no ecos binary in the ecospy wheel at {src}")
    if folder is None:
        cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        folder = cache / "armcosim" / f"ecospy-{importlib.metadata.version('ecospy')}"
    from ...safeio import FileRefused, private_dir
    try:        # it goes first on PATH: only this user may write there (issue 26)
        dest = private_dir(folder, "folder of the ecos copy") / "ecos"
    except FileRefused as e:
        raise HostEnvError(str(e)) from None
    if not (dest.is_file() and dest.stat().st_size == src.stat().st_size
            and dest.stat().st_mtime >= src.stat().st_mtime and os.access(dest, os.X_OK)):
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_name(f".ecos.{os.getpid()}")
        shutil.copy2(src, tmp)
        tmp.chmod(tmp.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        os.replace(tmp, dest)       # atomic: a concurrent user never sees a half-copied binary
    return dest


def _prepend(folder: Path, value: str | None) -> str:
    return os.pathsep.join(p for p in (str(folder), value or "") if p)


def ecos_environment(base: dict | None = None, *, folder: str | os.PathLike | None = None,
                     pythonfmu: bool = True) -> dict[str, str]:
    """``base`` (default: ``os.environ``) made ready for the ``ecos`` binary.

    ``LD_LIBRARY_PATH`` gets the folder of :func:`tbb_library` in front, ``PATH`` the folder
    of :func:`ecos_executable` (``folder``); with ``pythonfmu`` (default) the variables of
    :func:`host_environment` are set too, which pythonfmu FMUs need and C FMUs do not.
    """
    env = dict(os.environ if base is None else base)
    if pythonfmu:
        env.update(host_environment())
    env["LD_LIBRARY_PATH"] = _prepend(tbb_library().parent, env.get("LD_LIBRARY_PATH"))
    env["PATH"] = _prepend(ecos_executable(folder).parent, env.get("PATH"))
    return env


def format_environment(env: dict[str, str], *, fmt: str = "sh") -> str:
    """``env`` as POSIX shell ``export`` lines (``fmt="sh"``) or a JSON object (``"json"``)."""
    if fmt == "sh":
        return "\n".join(f"export {k}={shlex.quote(v)}" for k, v in env.items()) + "\n"
    if fmt == "json":
        return json.dumps(env, indent=2) + "\n"
    raise ValueError(f"format: expected 'sh' or 'json', got {fmt!r}")
