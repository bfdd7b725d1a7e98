"""The observer interface of the master (``armcosim.master.observers``): declared hooks, read-only
values, a clear error for an object that is not an Observer, and the progress bar as an observer
that keeps the compiled loop (its interval is a multiple of ``Execution.CHUNK``).

Oracle for the values: the recorded columns of the same run (the observer sees the store the row
is copied from, so the figures must be equal, no tolerance); for the progress bar, the run without
it (bit-identical rows: an observer only reads).
"""
from __future__ import annotations

import numpy as np
import pytest

from armcosim.master import Execution, Observer, ProgressObserver, check_scenario, run_scenario
from armcosim.master import fastloop
from testfmus.scenarios import scenario

pytestmark = pytest.mark.integration

# 3000 points (more than one Execution.CHUNK): a C source feeding a C integrator
SOURCE_INTEGRATOR = scenario(stop=3.0, step=0.001,
                             components={"src": ("CSource.fmu", "offset = 0.25, slope = -1.5"),
                                         "int": ("CIntegrator.fmu", "x0 = 1.0")},
                             connections=[("src.y", "int.u")])


@pytest.fixture
def chain(fmu_dir, write_scenario):
    return write_scenario(SOURCE_INTEGRATOR)


def test_an_object_that_is_not_an_observer_is_a_type_error(chain):
    class DuckTyped:
        def stepped(self, k, time, values):
            pass

    with pytest.raises(TypeError, match=r"expected armcosim.master.Observer instances \(subclass it.*got DuckTyped"):
        Execution(check_scenario(chain), observers=[DuckTyped()])


def test_hooks_in_order_with_read_only_values(chain, monkeypatch):
    monkeypatch.setenv(fastloop.ENV, "1")
    calls = []

    class Probe(Observer):
        def bind(self, slots):
            calls.append("bind")
            self.iy = slots[("int", "y")]
            with pytest.raises(TypeError):
                slots[("int", "y")] = 0         # the layout is read-only too

        def started(self, system, *, columns):
            calls.append("started")
            self.seen = []

        def stepped(self, k, time, values):
            if k == 0:
                calls.append("stepped")
                with pytest.raises(ValueError, match="read-only"):
                    values[0] = 1.0
            self.seen.append(float(values[self.iy]))

        def finished(self, status):
            calls.append(f"finished {status}")

    probe = Probe()
    r = run_scenario(chain, observers=[probe], progress=False)
    assert calls == ["bind", "started", "stepped", "finished ok"]
    assert r.metadata["stepping_loop"] == "python"        # notified every point: the Python loop
    assert np.array_equal(np.array(probe.seen), np.asarray(r["int.y"]))


def test_the_progress_bar_is_an_observer_and_keeps_the_compiled_loop(chain, monkeypatch, capfd):
    monkeypatch.setenv(fastloop.ENV, "1")
    plain = run_scenario(chain, progress=False)
    capfd.readouterr()
    shown = run_scenario(chain, progress=True)
    err = capfd.readouterr().err
    assert plain.metadata["stepping_loop"] == shown.metadata["stepping_loop"] == "compiled"
    assert "step" in err and "3000" in err                 # tqdm's bar: n/3000 step
    for name in plain.data.dtype.names:
        assert np.array_equal(plain[name], shown[name])
    assert ProgressObserver.for_run(False) is None
    assert ProgressObserver.for_run(True).lazy is False
