"""Model exchange is bounded: every way it could run forever, go deaf to signals or misname a failure ends
in one clear error (issue 24, findings 4 and 5), on the built C test FMUs (``tools/testfmus/c/ball.c``;
``BadBall``/``BadBall3`` are the same ball compiled with ``-DFAULTS``: parameter ``fault`` 1 makes the event
iteration never converge, 2 makes der(v) NaN from ``t_fault`` = 0.5 s on, 3 makes the derivatives call fail).

Oracles: the closed form of the bouncing ball (``ball_oracle.py``) and its accumulation (Zeno) time
t* = t_k + 2 v_k / (g (1 - e)) after any impact k with rebound speed v_k (a geometric series of flights);
the FMUs' documented faults (time t_fault = 0.5 s); wall-clock bounds for the signals (2 s, the issue's).
The tests that ran forever on the old code run the CLI in a subprocess with a timeout.
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import armcosim
from armcosim.errors import StepError

from ball_oracle import ball

pytestmark = pytest.mark.integration

G, E = 9.81, 0.7

SC = """
[experiment]
stop = {stop}
step = {step}
[components.ball]
fmu = "{fmu}"
{params}
[components.ball.solver]
method = "{method}"
{solver}
"""


def _sc(write_scenario, *, fmu="BadBall.fmu", stop=1.0, step=0.01, params="", method="cvode", solver="",
        name="s.toml"):
    return write_scenario(SC.format(fmu=fmu, stop=stop, step=step, params=params, method=method, solver=solver),
                          name=name)


def _cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "armcosim.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


# ---------------------------------------------------------------- finding 4: the event iteration is bounded

@pytest.mark.parametrize("fmu,call,flag", [("BadBall.fmu", "fmi2NewDiscreteStates", "newDiscreteStatesNeeded"),
                                           ("BadBall3.fmu", "fmi3UpdateDiscreteStates", "discreteStatesNeedUpdate")])
def test_event_iteration_that_never_converges_is_a_clear_error(kinds_dir, write_scenario, tmp_path, fmu, call, flag):
    """Old code: hung at t = 0 (the subprocess times out)."""
    sc = _sc(write_scenario, fmu=fmu, params="parameters = { fault = 1 }")
    done = _cli("run", str(sc), "--out", str(tmp_path / "r"))
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    err = done.stderr
    assert f"ball: the event iteration did not converge: {call} still returned {flag} = true after 1000 " \
           "iterations at t = 0 s" in err
    assert f"initial event iteration of ball, {fmu}" in err and "max_event_iterations (now 1000)" in err
    assert json.loads((tmp_path / "r" / "run.json").read_text())["status"] == "failed"


def test_event_iteration_limit_is_configurable(kinds_dir, write_scenario):
    sc = _sc(write_scenario, params="parameters = { fault = 1 }", solver="max_event_iterations = 7")
    with pytest.raises(StepError, match="after 7 iterations at t = 0 s") as ei:
        armcosim.run_scenario(sc)
    assert ei.value.component == "ball" and ei.value.time == 0.0


@pytest.mark.parametrize("key,value,shown", [("max_event_iterations", "0", "0"), ("max_events_per_step", "2.5", "2.5"),
                                             ("max_event_iterations", "true", "True")])
def test_bounds_must_be_positive_integers(kinds_dir, write_scenario, key, value, shown):
    done = _cli("validate", str(_sc(write_scenario, fmu="Ball.fmu", solver=f"{key} = {value}")))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"[components.ball].solver.{key}: expected an integer >= 1, got {shown}" in done.stderr


# ---------------------------------------------------------------- finding 4: progress

@pytest.mark.parametrize("method", ["cvode", "scipy-RK45"])
def test_absurd_max_step_is_refused_at_validate(kinds_dir, write_scenario, method):
    """Old code: ``validate`` said OK, the run never advanced (scipy) or died after CVode's mxstep."""
    sc = _sc(write_scenario, fmu="Ball.fmu", stop=2.0, method=method, solver="max_step = 1e-300")
    done = _cli("validate", str(sc))
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stdout
    assert ("[components.ball.solver].max_step: 1e-300 s over the 2 s of the run means at least 2e+300 solver "
            "steps, more than 1e+09") in done.stderr
    # 1e9 steps is the bound: 2 s / 2e-9 s passes
    ok = _cli("validate", str(_sc(write_scenario, fmu="Ball.fmu", stop=2.0, method=method,
                                  solver="max_step = 2e-9", name="ok.toml")))
    assert ok.returncode == 0, ok.stderr


def test_no_progress_at_run_time_is_a_clear_error(kinds_dir, write_scenario, monkeypatch):
    """A max_step that passes validate but cannot get through one communication step: CVode stops after its
    100 000 internal steps (mxstep), scipy after SCIPY_MAX_EVALUATIONS evaluations (lowered here to 20 000 so
    the test is short; the default is 1.2e6), each with a message that says so (old code: scipy never
    returned; CVode said "fmi2DoStep(t=0, h=1) returned error ... CVode error (code -1) in module CVode,
    function /home/runner/...")."""
    from armcosim.master.fmi import kinds
    monkeypatch.setattr(kinds, "SCIPY_MAX_EVALUATIONS", 20000)
    with pytest.raises(StepError) as ei:
        armcosim.run_scenario(_sc(write_scenario, fmu="Ball3.fmu", step=1.0, method="scipy-RK45",
                                  solver="max_step = 1e-8"))
    msg = str(ei.value)
    assert msg.startswith("ball: scipy solve_ivp (RK45) made 20000 evaluations of the derivatives in one interval "
                          "and reached only t = ") and "no progress" in msg and "DoStep" not in msg
    # RK45: 6 evaluations a step of 1e-8 s (and the first step is chosen smaller)
    assert 0 < ei.value.time < 20000 / 6 * 1e-8 + 1e-12
    with pytest.raises(StepError) as ei:
        armcosim.run_scenario(_sc(write_scenario, fmu="Ball.fmu", step=1.0, solver="max_step = 1e-8",
                                  name="c.toml"))
    msg = str(ei.value)
    assert msg.startswith("ball: CVode failed: At t = ") and "mxstep steps taken before reaching tout" in msg
    assert "100000 internal steps" in msg and "DoStep" not in msg and "/home/runner" not in msg


# ---------------------------------------------------------------- finding 4: Zeno

def _zeno_time(t_before: float) -> float:
    """The ball's accumulation time from the last impact before ``t_before`` (closed form)."""
    bounces, state_at = ball(t_before)
    tk = bounces[-1]
    return tk + 2 * state_at(tk)[1] / (G * (1 - E))


@pytest.mark.parametrize("fmu", ["Ball.fmu", "Ball3.fmu"])
@pytest.mark.parametrize("method,before,after", [("cvode", 1e-3, 0.0), ("scipy-DOP853", 1e-8, 1e-8)])
def test_zeno_ball_stops_with_a_message_at_the_accumulation_point(kinds_dir, write_scenario, fmu, method,
                                                                 before, after):
    """Old code: 10 424 state events in the step [4.18, 4.19] s (CVode; scipy missed the second impact of a
    step), then exit 0 with the ball at -166 m at 10 s.

    With rtol = atol = 1e-10 the master follows the closed form to 2e-9 m / 1e-7 m/s (CVode; scipy 1e-13)
    up to 0.05 s before t* (tolerance 1e-6, as in test_master_kinds), and stops at t*: CVode within 1e-3 s
    before it (measured 5.4e-5 s: its located impacts drift), scipy within 1e-8 s (measured 3e-11 s after,
    as it steps just past each root)."""
    t_star = _zeno_time(4.0)
    assert 4.18 < t_star < 4.19
    sc = _sc(write_scenario, fmu=fmu, stop=10.0, method=method, solver="rtol = 1e-10\natol = 1e-10")
    with pytest.raises(StepError) as ei:
        armcosim.run_scenario(sc)
    e = ei.value
    assert "1001 events in one communication step (t = 4.18 to 4.19 s)" in str(e)
    assert "Zeno behaviour" in str(e) and "max_events_per_step (now 1000)" in str(e)
    assert t_star - before < e.time <= t_star + after
    d = e.result.data
    assert e.result.partial and d["time"][-1] == pytest.approx(4.18, abs=1e-12)
    _, state_at = ball(t_star - 0.02)
    keep = d["time"] <= t_star - 0.05
    exact = np.array([state_at(t) for t in d["time"][keep]])
    np.testing.assert_allclose(d["ball.h"][keep], exact[:, 0], atol=1e-6)
    np.testing.assert_allclose(d["ball.v"][keep], exact[:, 1], atol=1e-6)
    assert d["ball.h"][-1] > -1e-6        # above the floor (the old run went on below it)


def test_event_rate_limit_is_configurable_and_default_tolerances_stop_too(kinds_dir, write_scenario):
    t_star = _zeno_time(4.0)
    with pytest.raises(StepError, match="51 events in one communication step") as ei:
        armcosim.run_scenario(_sc(write_scenario, fmu="Ball3.fmu", stop=10.0, solver="max_events_per_step = 50"))
    # at rtol 1e-6 the located impacts drift: the accumulation comes a little early (measured 5.4e-3 s)
    assert t_star - 0.01 < ei.value.time <= t_star


# ---------------------------------------------------------------- finding 4: one signal ends any run

HANGS = {
    # (scenario kwargs): each ran for ever, deaf to SIGTERM, on the old code
    "event-iteration": dict(fmu="BadBall.fmu", params="parameters = { fault = 1 }",
                            solver="max_event_iterations = 1000000000000"),
    "scipy-tiny-steps": dict(fmu="Ball3.fmu", step=1.0, method="scipy-RK45", solver="max_step = 1e-8"),
    "cvode-tiny-steps": dict(fmu="BadBall3.fmu", step=1.0, solver="max_step = 1e-8"),
}
#: how long after run.json appears the signal is sent: "well inside the first step". CVode is
#: not stuck for ever any more: it gives up after its mxstep (100 000 internal steps, 1.7 s after
#: run.json on an idle 2-core machine, longer under load), and the 1.5 s of the others left it
#: a 0.2 s margin, lost now and then (the run then ended "mxstep" with exit 1 before the signal)
SIGNAL_AFTER = {"cvode-tiny-steps": 0.5}


@pytest.mark.parametrize("case,sig", [("event-iteration", signal.SIGTERM), ("scipy-tiny-steps", signal.SIGTERM),
                                      ("cvode-tiny-steps", signal.SIGTERM), ("scipy-tiny-steps", signal.SIGINT)])
def test_one_signal_ends_a_run_stuck_inside_a_step_within_2_s(kinds_dir, write_scenario, tmp_path, case, sig):
    sc = _sc(write_scenario, **HANGS[case])
    out = tmp_path / "r"
    proc = subprocess.Popen([sys.executable, "-m", "armcosim.cli", "run", str(sc), "--out", str(out),
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "run.json").exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        time.sleep(SIGNAL_AFTER.get(case, 1.5))   # well inside the first step by now
        assert proc.poll() is None, proc.communicate()
        t0 = time.monotonic()
        proc.send_signal(sig)
        try:
            _, err = proc.communicate(timeout=2.0)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{case}: still running 2 s after one {sig.name}")
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 128 + sig and "Traceback" not in err, err
    assert took < 2.0
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted" and meta["partial"] is True


# ---------------------------------------------------------------- finding 5: errors name what failed

DERIVATIVES = {"BadBall.fmu": "fmi2GetDerivatives", "BadBall3.fmu": "fmi3GetContinuousStateDerivatives"}


@pytest.mark.parametrize("method", ["cvode", "scipy-RK45"])
@pytest.mark.parametrize("fmu", sorted(DERIVATIVES))
def test_failing_derivatives_call_is_named_without_a_traceback(kinds_dir, write_scenario, tmp_path, fmu, method):
    """Old code: a traceback from fmpy's CVode callback, and the error named fmi2DoStep."""
    sc = _sc(write_scenario, fmu=fmu, params="parameters = { fault = 3 }", method=method)
    done = _cli("run", str(sc), "--out", str(tmp_path / "r"))
    assert done.returncode == 1
    assert "Traceback" not in done.stderr and "[ERROR]" not in done.stderr, done.stderr
    assert f"ball: {DERIVATIVES[fmu]} returned error at t = " in done.stderr
    assert "DoStep" not in done.stderr and "derivatives unavailable" in done.stderr
    with pytest.raises(StepError) as ei:
        armcosim.run_scenario(sc)
    # the failing call is at or after t_fault (CVode may probe ahead of the accepted solution)
    assert ei.value.time >= 0.5 and ei.value.status == "error"


INDICATORS = {"BadBall.fmu": "fmi2GetEventIndicators", "BadBall3.fmu": "fmi3GetEventIndicators"}


@pytest.mark.parametrize("method", ["cvode", "scipy-RK45"])
@pytest.mark.parametrize("fmu", sorted(INDICATORS))
def test_failing_event_indicators_call_is_named(kinds_dir, write_scenario, tmp_path, fmu, method):
    """The root function of CVode (C calls Python) fails: named, no traceback, CVode stopped."""
    sc = _sc(write_scenario, fmu=fmu, params="parameters = { fault = 4 }", method=method)
    done = _cli("run", str(sc), "--out", str(tmp_path / "r"))
    assert done.returncode == 1 and "Traceback" not in done.stderr and "[ERROR]" not in done.stderr, done.stderr
    assert f"ball: {INDICATORS[fmu]} returned error at t = " in done.stderr and "DoStep" not in done.stderr
    assert "event indicators unavailable" in done.stderr


@pytest.mark.parametrize("method", ["cvode", "scipy-RK45", "scipy-Radau"])
@pytest.mark.parametrize("fmu", sorted(DERIVATIVES))
def test_nan_derivatives_are_named_with_the_state(kinds_dir, write_scenario, fmu, method):
    """Old code: "fmi2DoStep ... CVode error ... mxstep steps" (or scipy's step-size message), no NaN named."""
    sc = _sc(write_scenario, fmu=fmu, params="parameters = { fault = 2 }", method=method)
    with pytest.raises(StepError) as ei:
        armcosim.run_scenario(sc)
    e = ei.value
    assert str(e).startswith("ball: NaN in the derivatives of v at t = ")
    assert f"{DERIVATIVES[fmu]} returned v' = nan" in str(e) and "DoStep" not in str(e)
    assert e.variable == "v" and 0.5 <= e.time < 0.6
    # the rows before t_fault are complete and right (the ball is the plain one until then)
    d = e.result.data
    assert d["time"][-1] == pytest.approx(0.49, abs=1e-12)


# ---------------------------------------------------------------- finding 5: the summary counts what ran

def test_summary_counts_the_steps_that_really_ran(kinds_dir, write_scenario, tmp_path):
    """Old code: a run that stopped at t = 0 said "200 steps"."""
    sc = write_scenario("""
[experiment]
stop = 2.0
step = 0.01
[components.s]
fmu = "Stopper.fmu"
parameters = { stop_time = 0.0 }
""")
    done = _cli("run", str(sc), "--out", str(tmp_path / "r"))
    assert done.returncode == 0, done.stderr
    assert "ended at t = 0 s: s asked to terminate, 0 of 200 steps of 0.01 s" in done.stdout
    meta = json.loads((tmp_path / "r" / "run.json").read_text())
    assert meta["steps_taken"] == 0 and meta["time_reached"] == 0.0
    # a model-exchange run that failed in its 51st step: 50 steps ran, time reached where it failed
    with pytest.raises(StepError) as ei:
        armcosim.run_scenario(_sc(write_scenario, params="parameters = { fault = 3 }", method="scipy-RK45",
                                  name="f.toml"))
    md = ei.value.result.metadata
    assert md["steps_taken"] == 49 and md["time_reached"] == pytest.approx(0.5, abs=1e-12)
    # a run that asked to terminate at 0.55 s, in the step from 0.5 s: 5 of 10 complete steps
    done = _cli("run", str(write_scenario("""
[experiment]
stop = 1.0
step = 0.1
[components.s]
fmu = "Stopper.fmu"
parameters = { stop_time = 0.55 }
""", name="t.toml")), "--out", str(tmp_path / "t"))
    assert "ended at t = 0.55 s: s asked to terminate, 5 of 10 steps of 0.1 s" in done.stdout, done.stdout
    meta = json.loads((tmp_path / "t" / "run.json").read_text())
    assert meta["steps_taken"] == 5 and meta["time_reached"] == 0.55
