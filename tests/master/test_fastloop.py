"""The compiled stepping loop (``armcosim.master.fastloop``) against the master's Python loop.

Oracle: the Python loop of ``Execution.run`` on the same scenario (``ARMCOSIM_FASTLOOP=0``),
which the rest of tests/master checks against analytic results.  Tolerance: none -- the C loop
makes the same FMI calls with the same arguments in the same order and copies the same
doubles, so every recorded column must be bit-identical (``np.array_equal``), and an error
must give the same StepError (message, component, time, status, variable) and the same
partial rows.  Each case also asserts which loop ran (``metadata["stepping_loop"]``), so a
silent fallback cannot make these comparisons vacuous.

The FMUs are the tiny C test FMUs of ``tools/testfmus/c/cosim_models.c`` (built by conftest.py).
"""
from __future__ import annotations

import logging
import os

import numpy as np
import pytest

from armcosim.errors import StepError
from armcosim.master import Execution, check_scenario, run_scenario
from armcosim.master import fastloop
from armcosim.master.observers import ValueObserver
from testfmus.scenarios import events, scenario

pytestmark = pytest.mark.integration

# 3000 steps (more than one 256-step chunk of the master's loop), a feedthrough gain between
# a source with Integer/Boolean outputs and an integrator
def chain(algo: str, *, src: str = "", integrator: str = "") -> str:
    """CSource -> CGain (k = 3) -> CIntegrator (x0 = 1), 3 s in steps of 1 ms; ``src`` and
    ``integrator``: more parameters of those two (", fail_time = 1.2345")."""
    return scenario(stop=3.0, step=0.001, algorithm=algo,
                    components={"src": ("CSource.fmu", f"offset = 0.25, slope = -1.5, mode = 2 {src}"),
                                "g": ("CGain.fmu", "k = 3.0"),
                                "int": ("CIntegrator.fmu", f"x0 = 1.0 {integrator}")},
                    connections=[("src.y", "g.u"), ("g.y", "int.u")])


EVENTS = events((0.001, '"g.k" = -2.0'), (0.5, '"g.k" = 7.5, "src.slope" = 0.5'), (0.501, '"g.k" = 1.0'),
                (3.0, '"g.k" = 4.0'))

# recorded: exchanged outputs (Real, Integer, Boolean) and record-only variables (Real, Integer)
OUTPUT = """
[output]
variables = ["src.y", "src.steps", "src.odd", "int.y", "g.k", "src.mode", "src.offset"]
output_interval = {interval}
"""


def _run(path, fast: bool, monkeypatch, **kw):
    monkeypatch.setenv(fastloop.ENV, "1" if fast else "0")
    try:
        r = run_scenario(path, progress=False, **kw)
        return r, None
    except StepError as e:
        return e.result, e


def _same(a, b) -> bool:
    names = a.data.dtype.names
    return names == b.data.dtype.names and len(a.data) == len(b.data) and \
        all(np.array_equal(a.data[n], b.data[n], equal_nan=a.data[n].dtype != object) for n in names)


def _compare(path, monkeypatch, **kw):
    fast, ef = _run(path, True, monkeypatch, **kw)
    slow, es = _run(path, False, monkeypatch, **kw)
    assert fast.metadata["stepping_loop"] == "compiled"
    assert slow.metadata["stepping_loop"] == "python"
    assert _same(fast, slow)
    assert (ef is None) == (es is None)
    if ef is not None:
        assert str(ef) == str(es)
        assert (ef.component, ef.time, ef.status, ef.variable) == (es.component, es.time, es.status, es.variable)
    assert fast.metadata["events_applied"] == slow.metadata["events_applied"]
    return fast, ef


@pytest.mark.parametrize("algo", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("extra", ["", "events", "output1", "output7", "events+output7"])
def test_bit_identical_to_the_python_loop(fmu_dir, write_scenario, monkeypatch, algo, extra):
    text = chain(algo)
    if "events" in extra:
        text += EVENTS
    if "output" in extra:
        text += OUTPUT.format(interval=0.001 * int(extra[-1]))  # 7 ms does not divide 3 s: stop row extra
    r, e = _compare(write_scenario(text), monkeypatch)
    assert e is None and r.metadata["status"] == "ok"
    assert r["time"][-1] == 3.0
    if "events" in extra:
        assert len(r.metadata["events_applied"]) == 4


def test_fmu_error_same_step_error_and_partial_rows(fmu_dir, write_scenario, monkeypatch):
    path = write_scenario(chain("jacobi", src=", fail_time = 1.2345"))
    r, e = _compare(path, monkeypatch)
    assert e is not None and e.component == "src" and e.status == "error"
    assert str(e).startswith("src: fmi2DoStep(t=1.234, h=0.001) returned error at t = 1.234 s.")
    assert r.partial and r["time"][-1] == pytest.approx(1.234)


@pytest.mark.parametrize("interval", [1, 7])
def test_non_finite_value_same_step_error_and_partial_rows(fmu_dir, write_scenario, monkeypatch, interval):
    text = chain("jacobi", src=", nan_time = 2.0005") + OUTPUT.format(interval=0.001 * interval)
    r, e = _compare(write_scenario(text), monkeypatch)
    assert e is not None and (e.component, e.variable, e.status) == ("src", "y", "non-finite")
    assert str(e).startswith("src: output y is nan (non-finite) at t = 2.001 s.")
    assert np.isnan(r["src.y"][-1]) and r["time"][-1] == pytest.approx(2.001)


@pytest.fixture(scope="module")
def monitor_fmu(fmu_dir, tmp_path_factory):
    """CMonitor (tools/testfmus/cosim.py): a local ``level`` = offset + slope t, NaN from ``nan_time`` on."""
    from testfmus import build_c_fmu
    return build_c_fmu("monitor", tmp_path_factory.mktemp("monitor"))


@pytest.mark.parametrize("interval", [1, 7])
def test_non_finite_record_only_value_keeps_its_row_in_both_loops(fmu_dir, monitor_fmu, write_scenario, monkeypatch,
                                                                  interval):
    """A recorded variable that is not exchanged (``mon.level``, a local) turns NaN at t >= 2.0005 s.

    Oracle: the row of the first recorded point at or after 2.0005 s is in the partial result,
    with the NaN and every other column read at that point, in the compiled and the Python
    loop alike (bit-identical, ``_compare``; before 6c3ca48 the Python loop dropped that row at
    k > 0). The row before holds level = offset + slope t exactly (no tolerance: the same
    float64 expression as the C code, with the FMU's time t_(k-1) + h).
    """
    text = scenario(stop=3.0, step=0.001, algorithm="jacobi",
                    components={"src": ("CSource.fmu", "offset = 0.25, slope = -1.5, mode = 2"),
                                "g": ("CGain.fmu", "k = 3.0"), "int": ("CIntegrator.fmu", "x0 = 1.0"),
                                "mon": (str(monitor_fmu), "offset = 0.5, slope = 2.0, nan_time = 2.0005")},
                    connections=[("src.y", "g.u"), ("g.y", "int.u")])
    text += (f'\n[output]\nvariables = ["src.y", "int.y", "mon.level", "g.k"]\n'
             f"output_interval = {0.001 * interval}\n")
    r, e = _compare(write_scenario(text), monkeypatch)
    assert e is not None and (e.component, e.variable, e.status) == ("mon", "level", "non-finite")
    k_bad = -(-2001 // interval) * interval                 # the first recorded point with t >= 2.0005 s
    t_bad = k_bad * 0.001
    assert str(e).startswith(f"mon: output level is nan (non-finite) at t = {t_bad:.9g} s.")
    assert r.partial and len(r.data) == k_bad // interval + 1   # rows 0 .. k_bad: the offending one kept
    assert r["time"][-1] == t_bad and np.isnan(r["mon.level"][-1])
    assert np.isfinite(r["mon.level"][:-1]).all()
    assert np.isfinite(r["int.y"]).all() and r["g.k"][-1] == 3.0      # the rest of the row was recorded
    k_prev = k_bad - interval
    assert r["mon.level"][-2] == 0.5 + 2.0 * ((k_prev - 1) * 0.001 + 0.001)   # the FMU's time: t_(k-1) + h


@pytest.mark.parametrize("fast", [True, False])
def test_an_execution_is_freed_with_its_last_reference(fmu_dir, write_scenario, monkeypatch, fast):
    """No reference cycle keeps a finished Execution (and its recording) alive until a gc pass.

    The compiled loop's LoopHost holds the Execution's bound methods; an Execution that kept its
    FastLoop made a cycle, and a run's memory stayed allocated into the next run (5% slower runs
    of the compiled loop, measured in benchmarks). Oracle: a weak reference is dead right after
    ``del`` with the cyclic collector off.
    """
    import gc
    import weakref

    monkeypatch.setenv(fastloop.ENV, "1" if fast else "0")
    system = check_scenario(write_scenario(chain("jacobi")))
    gc.collect()
    gc.disable()
    try:
        ex = Execution(system, progress=False)
        with ex:
            r = ex.run()
        assert r.metadata["stepping_loop"] == ("compiled" if fast else "python")
        ref = weakref.ref(ex)
        del ex
        assert ref() is None
    finally:
        gc.enable()


def test_warning_is_logged_and_the_run_goes_on(fmu_dir, write_scenario, monkeypatch, caplog):
    path = write_scenario(chain("jacobi", integrator=", warn_time = 0.7005") + EVENTS)
    with caplog.at_level(logging.WARNING, logger="armcosim.fmu"):
        r, e = _compare(path, monkeypatch)
    assert e is None and r.metadata["status"] == "ok"
    warned = [m.getMessage() for m in caplog.records if "returned warning" in m.getMessage()]
    assert len(warned) == 2, warned          # once per run, the same text from both loops
    assert warned[0] == warned[1] and "at t = 0.7 s" in warned[0]


def _reason(caplog) -> list[str]:
    return [m.getMessage() for m in caplog.records if "compiled stepping loop not used" in m.getMessage()]


def test_fallback_env_var_observer_pythonfmu(fmu_dir, write_scenario, monkeypatch, caplog):
    path = write_scenario(chain("jacobi") + EVENTS)
    fast, _ = _run(path, True, monkeypatch)
    caplog.set_level(logging.DEBUG, logger="armcosim.master")
    slow, _ = _run(path, False, monkeypatch)
    assert slow.metadata["stepping_loop"] == "python" and _same(fast, slow)
    assert _reason(caplog) == ["compiled stepping loop not used (Python loop instead): ARMCOSIM_FASTLOOP=0"]

    caplog.clear()
    monkeypatch.delenv(fastloop.ENV)
    obs = ValueObserver(["int.y"])
    with Execution(check_scenario(path), observers=[obs], progress=False) as ex:
        r = ex.run()
    assert r.metadata["stepping_loop"] == "python" and _same(r, fast) and len(obs.times) == 3001
    assert _reason(caplog) == ["compiled stepping loop not used (Python loop instead): an observer is "
                               "notified at every step"]

    # a pythonfmu FMU takes the compiled loop too (issue 29), with the same rows, and the same error
    # when its slave raises (a foreign pythonfmu slave: ZeroDivisionError in do_step from t = 0.1 s)
    caplog.clear()
    for fail_at, steps in ((100.0, 200), (0.1, 100)):
        mixed = write_scenario(chain("jacobi").replace('"CGain.fmu"',
                                                       '"AmMasterTestSlave.fmu"')
                               .replace("k = 3.0", f"fail_at = {fail_at}").replace(
                                   "stop = 3.0", "stop = 0.2"), name="mixed.toml")
        r, e = _run(mixed, True, monkeypatch)
        slow, es = _run(mixed, False, monkeypatch)
        assert r.metadata["stepping_loop"] == "compiled" and _same(r, slow)
        assert r.metadata["steps_taken"] == slow.metadata["steps_taken"] == steps
        assert (e is None) == (es is None) == (fail_at > 1.0)
        if e is not None:
            assert str(e) == str(es) and "ZeroDivisionError" in str(e), (str(e), str(es))
    assert not [m for m in _reason(caplog) if "pythonfmu" in m]


def test_no_compiler_falls_back_and_the_cache_is_keyed_by_the_source(fmu_dir, write_scenario, monkeypatch,
                                                                       caplog, tmp_path):
    path = write_scenario(chain("jacobi"))
    # a fresh cache and no compiler on PATH
    path_env = os.environ["PATH"]
    monkeypatch.setenv("ARMCOSIM_FASTLOOP_CACHE", str(tmp_path / "nocc"))
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    monkeypatch.delenv("CC", raising=False)
    caplog.set_level(logging.DEBUG, logger="armcosim.master")
    r, _ = _run(path, True, monkeypatch)
    assert r.metadata["stepping_loop"] == "python"
    assert _reason(caplog) == ["compiled stepping loop not used (Python loop instead): no C compiler found "
                               "($CC, cc, gcc)"]
    monkeypatch.setenv("PATH", path_env)
    # a fresh cache with a compiler: one library, named by the source hash, no temporary left
    cache = tmp_path / "cache"
    monkeypatch.setenv("ARMCOSIM_FASTLOOP_CACHE", str(cache))
    f, _ = _run(path, True, monkeypatch)
    assert f.metadata["stepping_loop"] == "compiled" and _same(f, r)
    libs = sorted(n for n in os.listdir(cache) if n.endswith(".so"))
    assert len(libs) == 1 and libs[0].startswith("fastloop-") and libs[0].endswith(".so"), libs


@pytest.mark.parametrize("fmu, why", [("Ball.fmu", "FMI 2.0, me"), ("Ball3.fmu", "FMI 3.0, me")])
def test_model_exchange_and_fmi3_take_the_python_loop(kinds_dir, write_scenario, monkeypatch, caplog, fmu, why):
    path = write_scenario(scenario(stop=0.5, step=0.01, components={"ball": fmu}))
    monkeypatch.delenv(fastloop.ENV, raising=False)
    caplog.set_level(logging.DEBUG, logger="armcosim.master")
    r = run_scenario(path, progress=False)
    assert r.metadata["stepping_loop"] == "python"
    assert _reason(caplog) == [f"compiled stepping loop not used (Python loop instead): ball is not an FMI 2.0 "
                               f"co-simulation FMU ({why})"]


STRINGS = scenario(stop=1.0, step=0.01, components={"a": ("Stopper.fmu", 'stop_time = 10.0, label = "A"'),
                                                    "b": ("Stopper.fmu", 'stop_time = 10.0, label = "B"'),
                                                    "src": ("CSource.fmu", "slope = 2.0")},
                   connections=[("a.echo", "b.note")])


@pytest.mark.parametrize("connected", [True, False])
def test_string_values_are_right_in_every_row(kinds_dir, fmu_dir, write_scenario, monkeypatch, connected):
    """Issue 24, finding 3: native FMI 2.0 FMUs with a String output (and a String connection).

    Oracle: the Stopper's equation (tools/testfmus/c/stopper.c): echo = label + ":" + note, so
    a.echo = "A:" and b.echo = "B:" + a.echo = "B:A:" at every point (b.note is "" unconnected).
    The compiled loop made only the numeric FMI calls and every String column was "" from the
    first step on, the connection not copied, with exit 0; the master must take the Python loop
    (it is the one that exchanges Strings) and say why in run.json (``stepping_loop_reason``).
    """
    text = STRINGS if connected else STRINGS.replace('to = "b.note"', 'to = "b.stop_time"').replace(
        'from = "a.echo"', 'from = "src.offset"').split("[[connections]]")[0]
    monkeypatch.delenv(fastloop.ENV, raising=False)
    r = run_scenario(write_scenario(text), progress=False)
    assert len(r.data) == 101
    assert list(r["a.echo"]) == ["A:"] * 101
    assert list(r["b.echo"]) == ["B:A:" if connected else "B:"] * 101
    # the numbers are stepped all the same: y = offset + slope t, the FMU's t a sum of 100 steps of
    # 0.01 (rounding below 1e-13 s)
    assert np.allclose(r["src.y"], 2.0 * r["time"], rtol=0, atol=1e-13) and r["time"][-1] == 1.0
    md = r.metadata
    assert md["stepping_loop"] == "python"
    why = md["stepping_loop_reason"]
    assert ("copies the String connections (a.echo -> b.note)" in why) == connected
    assert "reads the recorded String variables (a.echo, b.echo)" in why
    monkeypatch.setenv(fastloop.ENV, "0")
    slow = run_scenario(write_scenario(text), progress=False)
    assert _same(r, slow) and list(slow["b.echo"]) == list(r["b.echo"])
    assert slow.metadata["stepping_loop_reason"] == "ARMCOSIM_FASTLOOP=0"


def test_string_run_from_the_command_line(kinds_dir, fmu_dir, write_scenario, tmp_path, monkeypatch):
    """The same finding as a user meets it: ``armcosim run`` exits 0, the results read back from the
    run folder hold the Stopper's String values in every row (oracle: echo = label + ":" + note),
    and run.json says which loop ran and why."""
    import json

    from armcosim import results
    from armcosim.cli import main

    monkeypatch.delenv(fastloop.ENV, raising=False)
    out = tmp_path / "run"
    assert main(["run", str(write_scenario(STRINGS)), "--out", str(out), "--quiet", "--no-progress"]) == 0
    loaded = results.load(out)
    assert list(loaded["b.echo"]) == ["B:A:"] * 101 and list(loaded["a.echo"]) == ["A:"] * 101
    md = json.loads((out / "run.json").read_text())
    assert md["stepping_loop"] == "python"
    assert "copies the String connections (a.echo -> b.note)" in md["stepping_loop_reason"]


def test_the_reason_is_in_the_run_record(fmu_dir, write_scenario, monkeypatch):
    """``stepping_loop_reason``: null when the compiled loop stepped, the reason otherwise."""
    path = write_scenario(chain("jacobi"))
    monkeypatch.delenv(fastloop.ENV, raising=False)
    assert run_scenario(path, progress=False).metadata["stepping_loop_reason"] is None
    with Execution(check_scenario(path), observers=[ValueObserver(["int.y"])], progress=False) as ex:
        r = ex.run()
    assert r.metadata["stepping_loop_reason"] == "an observer is notified at every step"

@pytest.mark.parametrize("bad", range(4))
def test_a_non_finite_value_in_any_store_slot_stops_both_loops(fmu_dir, write_scenario, monkeypatch, bad):
    """Four sources, each feeding its own gain; source ``bad`` alone turns NaN at 0.5005 s.
    Whichever exchanged output holds the NaN (the first, a middle or the last slot of the
    value store), both loops stop with the same StepError naming that source at t = 0.501 s,
    and the run is partial (oracle: the Python loop, and the source chosen). Only the sources'
    outputs are recorded, so no record-only read can catch it instead."""
    comps, conns = {}, []
    for i in range(4):
        comps[f"s{i}"] = ("CSource.fmu", f"offset = {i + 1}.0, slope = 0.5" + (", nan_time = 0.5005" if i == bad else ""))
        comps[f"g{i}"] = ("CGain.fmu", "k = 2.0")
        conns.append((f"s{i}.y", f"g{i}.u"))
    out = '\n[output]\nvariables = ["s0.y", "s1.y", "s2.y", "s3.y"]\n'
    text = scenario(stop=1.0, step=0.001, algorithm="jacobi", components=comps, connections=conns) + out
    r, e = _compare(write_scenario(text), monkeypatch)
    assert e is not None and (e.component, e.variable, e.status) == (f"s{bad}", "y", "non-finite")
    assert str(e).startswith(f"s{bad}: output y is nan (non-finite) at t = 0.501 s.")
    assert r.partial and r["time"][-1] == pytest.approx(0.501)
