"""``armcosim host-env``: the environment a non-Python host needs for pythonfmu FMUs.

Oracle: the running interpreter (sysconfig, numpy's location), and a separate process that
loads a pythonfmu FMU with that environment (``test_hosts.py`` runs the ``ecos`` binary
with it on the whole case-1 system).
"""
from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from armcosim import hostenv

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
    proc = subprocess.run([sys.executable, "-m", "armcosim.hostenv", "--format", fmt], capture_output=True,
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
    hostenv.add_parser(sub)
    args = ap.parse_args(["host-env", "--format", "json"])
    assert args.func is hostenv.run and args.format == "json"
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
    assert hostenv.run(argparse.Namespace(format="sh")) == 1
    assert "armcosim host-env: no shared libpython" in capsys.readouterr().err


def test_format_rejects_unknown():
    with pytest.raises(ValueError, match="expected 'sh' or 'json'"):
        hostenv.format_environment({"A": "1"}, fmt="fish")
