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
