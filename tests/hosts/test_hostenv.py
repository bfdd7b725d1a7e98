"""``armcosim host-env``: the environment a non-Python host needs for pythonfmu FMUs.

Oracle: the running interpreter (sysconfig, numpy's location), and a separate process that
loads a pythonfmu FMU with that environment (``test_hosts.py`` runs the ``ecos`` binary
with it on the whole case-1 system).
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from armcosim.cli import host_env
from armcosim.master.fmi import hostenv

pytestmark = pytest.mark.unit


def test_environment_points_at_this_interpreter():
    env = hostenv.host_environment()
    assert list(env) == list(hostenv.VARIABLES)
    lib = Path(env["LD_PRELOAD"])
    assert lib.is_file() and lib.name.startswith("libpython3")
    assert env["PYTHONHOME"].split(":")[0] == sys.base_prefix
    import numpy
    assert Path(numpy.__file__).resolve().is_relative_to(Path(env["PYTHONPATH"]))


def test_the_preloaded_library_is_a_shared_libpython():
    out = subprocess.run(["readelf", "-d", hostenv.host_environment()["LD_PRELOAD"]], capture_output=True,
                         text=True)
    if out.returncode == 0:
        assert "SONAME" in out.stdout and "libpython" in out.stdout


@pytest.mark.parametrize("fmt", ["sh", "json"])
def test_module_entry_point_prints_the_environment(fmt):
    proc = subprocess.run([sys.executable, "-m", "armcosim.cli", "host-env", "--format", fmt], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    env = hostenv.host_environment()
    if fmt == "json":
        assert json.loads(proc.stdout) == env
    else:
        lines = proc.stdout.strip().splitlines()
        assert lines == [f"export {k}={shlex.quote(v)}" for k, v in env.items()]
        # and the shell reads it back unchanged
        shown = subprocess.run(["sh", "-c", proc.stdout + 'printf "%s\\n" "$LD_PRELOAD" "$PYTHONHOME" "$PYTHONPATH"'],
                               capture_output=True, text=True)
        assert shown.stdout.splitlines() == list(env.values())


def test_cli_parser_registration():
    ap = argparse.ArgumentParser(prog="armcosim")
    sub = ap.add_subparsers(dest="command")
    host_env.add_parser(sub)
    args = ap.parse_args(["host-env", "--format", "json"])
    assert args.func is host_env.run and args.format == "json"
    with pytest.raises(SystemExit):
        ap.parse_args(["host-env", "--format", "csh"])


def test_missing_libpython_is_a_clear_error(monkeypatch, capsys):
    import sysconfig
    real = sysconfig.get_config_var
    monkeypatch.setattr(sysconfig, "get_config_var",
                        lambda k: {"LIBDIR": "/nonexistent", "INSTSONAME": "libpython3.99.so.1.0",
                                   "LDLIBRARY": "libpython3.99.so", "MULTIARCH": None}.get(k, real(k)))
    monkeypatch.setattr(sys, "base_prefix", "/nonexistent")
    with pytest.raises(hostenv.HostEnvError, match="no shared libpython"):
        hostenv.libpython_path()
    assert host_env.run(argparse.Namespace(format="sh")) == 1
    assert "armcosim host-env: no shared libpython" in capsys.readouterr().err


def test_format_rejects_unknown():
    with pytest.raises(ValueError, match="expected 'sh' or 'json'"):
        hostenv.format_environment({"A": "1"}, fmt="fish")


# --- Ecos: libtbb.so.12 of the tbb wheel (no Debian libtbb12 needed) ------------------------

_BARE = {k: v for k, v in os.environ.items() if k not in ("LD_LIBRARY_PATH", "LD_PRELOAD")}


def _system_has_libtbb() -> bool:
    """Whether the dynamic loader finds a libtbb.so.12 by itself (Debian's libtbb12)."""
    out = subprocess.run(["/sbin/ldconfig", "-p"], capture_output=True, text=True)
    return "libtbb.so.12 " in out.stdout


@pytest.mark.extra("hosts", "tbb")
def test_tbb_library_is_the_wheels_from_its_file_list():
    import importlib.metadata
    lib = hostenv.tbb_library()
    assert lib.name == "libtbb.so.12" and lib.is_file()
    listed = [Path(importlib.metadata.distribution("tbb").locate_file(f)).resolve()
              for f in importlib.metadata.files("tbb")]
    assert lib in listed
    out = subprocess.run(["readelf", "-d", str(lib)], capture_output=True, text=True)
    if out.returncode == 0:
        assert "Library soname: [libtbb.so.12]" in out.stdout


@pytest.mark.extra("hosts", "ecospy", "tbb")
def test_load_tbb_lets_ecospy_import_in_a_bare_process():
    """A fresh interpreter without LD_LIBRARY_PATH: ecospy imports after load_tbb, and the
    libtbb in the process's memory map is the wheel's. Without load_tbb the import fails
    unless the system's loader has its own libtbb.so.12 (then that half is not checked)."""
    code = ("import sys; from armcosim.master.fmi.hostenv import import_ecospy, load_tbb\n"
            "lib = load_tbb(); ecospy = import_ecospy()\n"
            "maps = open('/proc/self/maps').read()\n"
            "print(ecospy.EcosLib.version(), str(lib) in maps)")
    proc = subprocess.run([sys.executable, "-c", code], env=_BARE, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["v0.7.2", "True"]
    if not _system_has_libtbb():
        plain = subprocess.run([sys.executable, "-c", "import ecospy"], env=_BARE, capture_output=True,
                               text=True, timeout=120)
        assert plain.returncode != 0 and "libtbb.so.12" in plain.stderr


@pytest.mark.extra("hosts", "ecospy", "tbb")
def test_host_env_ecos_runs_the_ecos_binary(tmp_path):
    """``eval "$(armcosim host-env --ecos)"`` then ``ecos --version``, as the README does."""
    env = dict(_BARE, XDG_CACHE_HOME=str(tmp_path / "cache"))
    script = f'eval "$({shlex.quote(sys.executable)} -m armcosim.cli host-env --ecos)" && command -v ecos && ecos --version'
    proc = subprocess.run(["sh", "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    where, version = proc.stdout.split()[-2:]
    assert Path(where) == tmp_path / "cache" / "armcosim" / "ecospy-0.7.2" / "ecos"
    assert version == "v0.7.2"


def test_missing_tbb_names_the_extra(monkeypatch, capsys):
    import importlib.metadata

    def absent(name):
        raise importlib.metadata.PackageNotFoundError(name)
    monkeypatch.setattr(importlib.metadata, "distribution", absent)
    with pytest.raises(hostenv.HostEnvError, match=r"needs the 'hosts' extra: pip install 'armcosim\[hosts\]'"):
        hostenv.tbb_library()
    assert host_env.run(argparse.Namespace(format="sh", ecos=True)) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'hosts' extra" in err[0]
