"""The pythonfmu compatibility layer wraps slave classes only for the pythonfmu versions it was checked against."""
from __future__ import annotations

import logging
import sys
import types

import pytest

from armcosim.master.fmi import pythonfmu as compat

pytestmark = pytest.mark.unit


def _slave_module(tmp_path, monkeypatch, name):
    class Slave:
        def do_step(self, t, h):
            raise ValueError("boom")

        def _get_log_queue(self):
            return []
    Slave.__module__ = name
    mod = types.ModuleType(name)
    mod.Slave = Slave
    monkeypatch.setitem(sys.modules, name, mod)
    (tmp_path / "resources").mkdir()
    (tmp_path / "resources" / "slavemodule.txt").write_text(name)
    return Slave


@pytest.mark.parametrize("version, wrapped", [("0.7.0", True), ("0.9.1", False)])
def test_wraps_only_tested_versions(tmp_path, monkeypatch, caplog, version, wrapped):
    Slave = _slave_module(tmp_path, monkeypatch, f"guard_slave_{version.replace('.', '_')}")
    monkeypatch.setitem(sys.modules, "pythonfmu", types.SimpleNamespace(__version__=version))
    monkeypatch.setattr(compat, "_warned", set())
    with caplog.at_level(logging.WARNING, logger="armcosim.master"):
        assert compat.capture_exceptions(tmp_path) is True          # a pythonfmu slave either way
    assert bool(Slave.__dict__.get("__armcosim_wrapped__")) is wrapped
    warned = [r for r in caplog.records if "not one of the tested versions" in r.getMessage()]
    assert len(warned) == (0 if wrapped else 1)
    inst = Slave()
    inst.instance_name = "ctrl"
    with pytest.raises(ValueError, match="boom"):                    # behaviour unchanged: re-raised
        inst.do_step(0.0, 0.1)
    text = compat.take_exception("ctrl")
    if wrapped:
        assert text.startswith("ValueError: boom (in ") and "do_step" in text
    else:
        assert text is None


_EXIT_PROBE = """
import sys
from armcosim import run_scenario
r = run_scenario(sys.argv[1], fmu_path=[sys.argv[2]], progress=False)
print("run done", r.metadata["status"])
"""


@pytest.mark.integration
def test_a_foreign_pythonfmu_fmu_leaves_no_use_after_free_at_exit(fmu_dir, tmp_path):
    """A pythonfmu FMU built by plain ``pythonfmu build`` (no loader of ours) run by the master:
    at exit, pythonfmu 0.7 resets its freed PyState again (docs/pythonfmu-notes.md, row 8), the
    "corrupted double-linked list" abort (exit 134) seen now and then after tests/master. The
    master resets it first (fmi.pythonfmu.release_state_at_exit). Oracle: valgrind, which sees
    the write into freed memory every time: no invalid access whose stack passes through the
    FMU's binary (glibc's own strncmp on the loader's rpath is not FMU code and not counted)."""
    import os
    import shutil
    import subprocess

    from subproc import report

    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed (it is on this project's machine image)")
    (tmp_path / "s.toml").write_text('[experiment]\nstop = 0.05\nstep = 0.01\n'
                                     '[components.py]\nfmu = "AmMasterTestSlave.fmu"\n')
    (tmp_path / "probe.py").write_text(_EXIT_PROBE)
    out = subprocess.run([valgrind, "-q", "--num-callers=30", sys.executable, str(tmp_path / "probe.py"),
                          str(tmp_path / "s.toml"), str(fmu_dir)],
                         capture_output=True, text=True, cwd=tmp_path, timeout=600,
                         env={**os.environ, "PYTHONMALLOC": "malloc"})
    assert out.returncode == 0, report(out)
    assert "run done ok" in out.stdout
    # valgrind's records: lines "==pid== text", one record up to the next "==pid== " line
    import re
    records, current = [], []
    for line in out.stderr.splitlines():
        text = re.sub(r"^==\d+== ?", "", line)
        if not text.strip():
            if current:
                records.append("\n".join(current))
            current = []
        else:
            current.append(text)
    records.append("\n".join(current))
    bad = [r for r in records if r.startswith("Invalid") and "AmMasterTestSlave.so" in r]
    assert not bad, "\n\n".join(bad)
