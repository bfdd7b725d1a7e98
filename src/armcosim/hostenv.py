"""``armcosim host-env``: the environment a non-Python host needs to load pythonfmu FMUs.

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

    eval "$(python3 -m armcosim.hostenv)"       # or: eval "$(armcosim host-env)"
    ecos sim system.ssp --stopTime 12.566 --stepSize 0.001

Hosts that run in a Python process which already has libpython loaded (fmpy, ecospy,
libcosimpy, our master) need none of this; FMUs written in C (``TwoLinkArmC``) need it in
no host.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shlex
import sys
import sysconfig
from pathlib import Path

from .errors import ArmCosimError

#: The variables :func:`host_environment` sets, in the order they are printed.
VARIABLES = ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")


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


def format_environment(env: dict[str, str], *, fmt: str = "sh") -> str:
    """``env`` as POSIX shell ``export`` lines (``fmt="sh"``) or a JSON object (``"json"``)."""
    if fmt == "sh":
        return "\n".join(f"export {k}={shlex.quote(v)}" for k, v in env.items()) + "\n"
    if fmt == "json":
        return json.dumps(env, indent=2) + "\n"
    raise ValueError(f"format: expected 'sh' or 'json', got {fmt!r}")


def _configure(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--format", choices=("sh", "json"), default="sh",
                   help="sh: export lines for eval (default); json: an object")
    p.set_defaults(func=run)
    return p


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``host-env`` on an ``argparse`` subparsers object."""
    return _configure(subparsers.add_parser(
        "host-env", help="print the environment a non-Python host needs for pythonfmu FMUs",
        description=__doc__.split("\n\n")[0]))


def run(args: argparse.Namespace) -> int:
    """Print the environment; 1 (with the reason on stderr) if there is none."""
    try:
        env = host_environment()
    except HostEnvError as exc:
        print(f"armcosim host-env: {exc}", file=sys.stderr)
        return 1
    sys.stdout.write(format_environment(env, fmt=args.format))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = _configure(argparse.ArgumentParser(prog="python3 -m armcosim.hostenv",
                                            description=__doc__.split("\n\n")[0]))
    return run(ap.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
