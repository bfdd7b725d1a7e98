"""algorithm = "adaptive", extrapolation = "richardson" (master/richardson.py): three tracks and global
extrapolation, on C FMUs with FMU state (CIntegratorS, CGainS, CSourceS), against closed forms.

Oracles: x' = -3x under Jacobi is explicit Euler, so a step h multiplies x by (1 - 3h) exactly: the three
tracks over the steps the run reports are products of (1 - 3H/p)^p for p = 1, 2, 4, and the exact solution is
exp(-3t). The ramp x' = t, input held, gains t0*h per step (exact t0*h + h²/2): its error is exactly first
order in the step (h²/2 per step), so the extrapolation is exact and its estimate zero.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from armcosim import run_scenario
from armcosim.cli import main
from testfmus.scenarios import events, scenario

pytestmark = [pytest.mark.fmu, pytest.mark.integration]


def decay(*, extra: str, tail: str = "", stop=2.0, step="1e-4") -> str:
    text = scenario(stop=stop, step=step, algorithm="adaptive",
                    components={"int": ("CIntegratorS.fmu", "x0 = 1.0"), "gain": ("CGainS.fmu", "k = -3.0, bypass = false")},
                    connections=[("int.y", "gain.u"), ("gain.y", "int.u")],
                    tail="[output]\noutput_interval = 0.1\n" + tail)
    return text.replace(f"step = {step}\n", f"step = {step}\nextrapolation = \"richardson\"\n{extra}", 1)


def test_decay_rows_are_the_extrapolation_of_three_tracks(fmu_dir, write_scenario):
    """Every row is 2 x(H/4) - x(H/2) of the Euler products over the reported steps, to rounding; the error
    estimate at the end is (2 x¼ - 3 x½ + xH)/3 of those products, and it is within a factor 1.5 of the true
    error exp(-6) - x (the expansion in H holds: a linear system with smooth steps)."""
    r = run_scenario(write_scenario(decay(extra="rtol = 1e-6\natol = 1e-9\nstep_max = 0.1\n")))
    np.testing.assert_allclose(r["time"], np.arange(21) * 0.1, rtol=0, atol=1e-12)
    a = r.metadata["adaptive"]
    assert a["extrapolation"] == "richardson"
    steps = np.array(a["steps"]["rows"])
    assert a["do_step_calls"] == 2 * 10 * a["accepted"] + 2 * 10 * a["rejected"]
    np.testing.assert_allclose(np.cumsum(steps[:, 1]), steps[:, 0], rtol=0, atol=1e-12)
    assert steps[:, 1].max() > 10 * steps[0, 1]                   # the step grew as x decayed
    tracks = [np.cumprod((1 - 3.0 * steps[:, 1] / p) ** p) for p in (1, 2, 4)]
    on_rows = np.isin(np.round(steps[:, 0], 9), np.round(r["time"], 9))
    x_h, x_2, x_4 = (t[on_rows] for t in tracks)
    np.testing.assert_allclose(r["int.y"][1:], 2 * x_4 - x_2, rtol=1e-11)
    est = a["error_estimate"]["int.y"]
    assert est == pytest.approx((2 * x_4[-1] - 3 * x_2[-1] + x_h[-1]) / 3, rel=1e-8)
    true = math.exp(-6.0) - r.final("int.y")
    assert 1 / 1.5 < est / true < 1.5, (est, true)
    # second order: far better than the best track alone, and than the old step doubling at this tolerance
    assert abs(true) < abs(math.exp(-6.0) - x_4[-1]) / 20


def test_tolerance_moves_the_error(fmu_dir, write_scenario):
    """A tolerance 1000 times tighter: the local error of R2 is ~ H³, so steps about 10 times shorter and the
    global error (~ H²) about 100 times smaller; asserted at least 20 times."""
    def err(tol, name):
        r = run_scenario(write_scenario(decay(extra=f"rtol = {tol}\natol = {tol * 1e-3}\nstep_max = 0.1\n"),
                                        name=name))
        return abs(math.exp(-6.0) - r.final("int.y")), r.metadata["adaptive"]["accepted"]

    e1, n1 = err(1e-4, "a.toml")
    e2, n2 = err(1e-7, "b.toml")
    assert e2 < e1 / 20, (e1, e2)
    assert n2 > 3 * n1, (n1, n2)


def test_ramp_is_extrapolated_exactly(fmu_dir, write_scenario):
    """x' = t held over a step: each track is off by sum(h²)/2 / p exactly, so R2 is exact and its estimate 0."""
    text = scenario(stop=1.0, step=0.01, algorithm="adaptive",
                    components={"src": "CSourceS.fmu", "int": "CIntegratorS.fmu"}, connections=[("src.y", "int.u")],
                    tail="[output]\noutput_interval = 0.25\n")
    r = run_scenario(write_scenario(text.replace("step = 0.01\n", "step = 0.01\nstep_max = 0.25\n"
                                                 "extrapolation = \"richardson\"\n")))
    a = r.metadata["adaptive"]
    np.testing.assert_allclose(r["int.y"], r["time"] ** 2 / 2, rtol=0, atol=1e-14)
    assert abs(a["error_estimate"]["int.y"]) < 1e-14


def test_events_apply_in_every_track(fmu_dir, write_scenario):
    """k changes from -3 to -1 at 0.5503 s: a step boundary, and every track takes it (the rows after it are the
    closed form of the three tracks with the new factor)."""
    r = run_scenario(write_scenario(decay(extra="rtol = 1e-5\natol = 1e-8\n",
                                          tail=events((0.5503, '"gain.k" = -1.0')))))
    steps = np.array(r.metadata["adaptive"]["steps"]["rows"])
    assert np.any(np.abs(steps[:, 0] - 0.5503) < 1e-12)
    k = np.where(steps[:, 0] <= 0.5503 + 1e-12, -3.0, -1.0)
    tracks = [np.cumprod((1 + k * steps[:, 1] / p) ** p) for p in (1, 2, 4)]
    on_rows = np.isin(np.round(steps[:, 0], 9), np.round(r["time"], 9))
    np.testing.assert_allclose(r["int.y"][1:], 2 * tracks[2][on_rows] - tracks[1][on_rows], rtol=1e-11)


def test_extrapolation_key_checked(fmu_dir, write_scenario, capsys):
    """A misspelt value and the key under another algorithm: one paragraph naming the key, exit 2."""
    p = write_scenario(decay(extra="").replace('extrapolation = "richardson"', 'extrapolation = "richardsen"'))
    assert main(["validate", str(p)]) != 0
    err = capsys.readouterr().err
    assert "[experiment].extrapolation" in err and "richardson" in err and "Traceback" not in err
    p = write_scenario(decay(extra="").replace('algorithm = "adaptive"', 'algorithm = "jacobi"'), name="j.toml")
    assert main(["validate", str(p)]) != 0
    err = capsys.readouterr().err
    assert "[experiment].extrapolation" in err and "adaptive" in err


def test_the_default_and_the_step_size_plot(fmu_dir, write_scenario, tmp_path, capsys):
    """Without the key, "adaptive" extrapolates (the run knows its error); `armcosim plot` draws h(t)."""
    pytest.importorskip("matplotlib")
    path = write_scenario(decay(extra="rtol = 1e-4\natol = 1e-7\n").replace('extrapolation = "richardson"\n', ""))
    assert main(["run", str(path), "--out", str(tmp_path / "a")]) == 0
    import json
    meta = json.loads((tmp_path / "a" / "run.json").read_text())
    assert meta["adaptive"]["extrapolation"] == "richardson"
    assert main(["plot", str(tmp_path / "a")]) == 0
    assert (tmp_path / "a" / "plots" / "step_size.png").stat().st_size > 5000


@pytest.mark.filterwarnings("ignore:.*(unfed|declares no unit)")
def test_fmi3_cosimulation_component_rolls_back_and_is_extrapolated(kinds_dir, fmu_dir, write_scenario):
    """An FMI 3.0 co-simulation FMU (AllTypes3: x' = u[1], explicit Euler with u held) fed the ramp src.y = t
    by an FMI 2.0 one: the tracks are off by sum(h²)/2/p, so the rows are t²/2 exactly (fmi3GetFMUState,
    fmi3SetFMUState, fmi3FreeFMUState through the adapter)."""
    text = scenario(stop=1.0, step=0.01, algorithm="adaptive",
                    components={"src": "CSourceS.fmu", "a": "AllTypes3.fmu"}, connections=[("src.y", "a.u[1]")],
                    tail="[output]\noutput_interval = 0.25\n")
    r = run_scenario(write_scenario(text.replace("step = 0.01\n", "step = 0.01\nstep_max = 0.25\n")))
    np.testing.assert_allclose(r["a.x"], r["time"] ** 2 / 2, rtol=0, atol=1e-14)
    a = r.metadata["adaptive"]
    assert a["rejected"] == 0 and a["h_max"] == pytest.approx(0.25)      # no error to control: the step grows
    assert abs(a["error_estimate"]["a.x"]) < 1e-14


@pytest.mark.parametrize("fmu", ["Ball.fmu", "Ball3.fmu"])
def test_model_exchange_component_under_adaptive(kinds_dir, write_scenario, fmu):
    """The bouncing ball (model exchange, FMI 2.0 and 3.0; impacts located by the master's solver) under
    "adaptive": each track restarts the solver from the restored state; with no coupling the tracks agree to
    the solver's tolerance, so the rows are the closed form to 1e-6 as under the fixed step
    (test_master_kinds.py), through four impacts and the kick at 1.2 s."""
    from ball_oracle import ball
    text = (f'[experiment]\nstop = 3.0\nstep = 0.01\nalgorithm = "adaptive"\nstep_max = 0.1\n'
            f'[output]\noutput_interval = 0.1\n[components.ball]\nfmu = "{fmu}"\n'
            '[components.ball.solver]\nmethod = "cvode"\nrtol = 1e-10\natol = 1e-10\n')
    r = run_scenario(write_scenario(text))
    _, state_at = ball(3.0)
    exact = np.array([state_at(t) for t in r["time"]])
    np.testing.assert_allclose(r["ball.h"], exact[:, 0], atol=1e-6)
    np.testing.assert_allclose(r["ball.v"], exact[:, 1], atol=1e-6)
    assert r.final("ball.bounces") == 4


@pytest.mark.parametrize("mode", ["richardson", "none"])
def test_early_stop_lands_where_the_fixed_step_does(kinds_dir, write_scenario, mode):
    """AllTypes3 asks to terminate (fmi3DoStep terminateSimulation) in the step that passes stop_time = 0.55 s:
    under "adaptive" the first trial over (0.5, 0.6] asks, and the run ends there, terminated (not partial), at
    0.6 s like the fixed step of 0.1 s (test_master_kinds.py), with x' = 1 exact on the last row."""
    res = run_scenario(write_scenario(f"""
[experiment]
stop = 1.0
step = 0.01
algorithm = "adaptive"
extrapolation = "{mode}"
[output]
output_interval = 0.1
[components.a]
fmu = "AllTypes3.fmu"
parameters = {{ stop_time = 0.55 }}
"""))
    assert res.metadata["status"] == "terminated" and not res.partial
    assert res.metadata["terminated"]["component"] == "a"
    assert res.time[-1] == pytest.approx(0.6, abs=1e-12) and res.final("a.x") == pytest.approx(0.6, abs=1e-14)


def test_recorded_inputs_are_extrapolated_like_the_outputs(fmu_dir, write_scenario):
    """A recorded variable that is not an exchanged output (the input int.u, read at record time into the extra
    columns) is extrapolated like the outputs: int.u = gain.y = -3 int.y holds on every row, to rounding (the
    finest track's int.u alone would be -3 x(H/4), off by the extrapolation)."""
    text = decay(extra="rtol = 1e-5\natol = 1e-8\nstep_max = 0.1\n").replace(
        "[output]\n", '[output]\nvariables = ["int.y", "int.u", "gain.y"]\n', 1)
    r = run_scenario(write_scenario(text))
    np.testing.assert_allclose(r["int.u"], -3.0 * r["int.y"], rtol=1e-12)
    np.testing.assert_allclose(r["int.u"], r["gain.y"], rtol=1e-12)
    assert abs(r.metadata["adaptive"]["error_estimate"]["int.u"]
               + 3.0 * r.metadata["adaptive"]["error_estimate"]["int.y"]) < 1e-12


def test_extrapolation_and_estimate_hold_for_every_decay_rate_and_tolerance(fmu_dir, tmp_path):
    """Property (hypothesis, derandomised): for x' = k x with k in [-6, -0.5] and rtol in [1e-7, 1e-4], every row
    is 2 x(H/4) - x(H/2) of the Euler products over the steps the run reports (to rounding), the final error is at
    most 30 rtol (x0 = 1), and the run.json estimate is the true error within a factor 2 (the asymptotic regime: the
    step control keeps H small enough that c2 H² dominates the remainder)."""
    hypothesis = pytest.importorskip("hypothesis")
    from hypothesis import given, settings, strategies as st

    @settings(max_examples=12, deadline=None, derandomize=True, database=None,
              suppress_health_check=[hypothesis.HealthCheck.function_scoped_fixture])
    @given(k=st.floats(-6.0, -0.5), rtol=st.sampled_from([1e-4, 1e-5, 1e-6, 1e-7]))
    def check(k, rtol):
        text = scenario(stop=2.0, step="1e-4", algorithm="adaptive",
                        components={"int": ("CIntegratorS.fmu", "x0 = 1.0"),
                                    "gain": ("CGainS.fmu", f"k = {k!r}, bypass = false")},
                        connections=[("int.y", "gain.u"), ("gain.y", "int.u")],
                        tail="[output]\noutput_interval = 0.1\n")
        p = tmp_path / "p.toml"
        p.write_text(text.replace("step = 1e-4\n", f"step = 1e-4\nrtol = {rtol!r}\natol = {rtol * 1e-3!r}\n"
                                                   "step_max = 0.1\n", 1))
        r = run_scenario(p, fmu_path=[fmu_dir], progress=False)
        a = r.metadata["adaptive"]
        steps = np.array(a["steps"]["rows"])
        tracks = [np.cumprod((1 + k * steps[:, 1] / q) ** q) for q in (1, 2, 4)]
        on_rows = np.isin(np.round(steps[:, 0], 9), np.round(r["time"], 9))
        np.testing.assert_allclose(r["int.y"][1:], 2 * tracks[2][on_rows] - tracks[1][on_rows], rtol=1e-11)
        true = math.exp(2.0 * k) - r.final("int.y")
        assert abs(true) <= 30 * rtol, (k, rtol, true)          # the tolerance is local, relative to |x| <= 1
        est = a["error_estimate"]["int.y"]
        assert 0.5 < est / true < 2.0, (k, rtol, est, true)
    check()


def test_rows_are_streamed_to_disk_while_the_adaptive_run_steps(fmu_dir, write_scenario, tmp_path):
    """Like the fixed-step loop, the adaptive drivers append rows to results.csv as they are recorded (a crash
    then keeps what was computed): an observer sees the file grow during the run, not only at its end."""
    from armcosim.master import Execution, Observer, resolve
    from armcosim.results import ResultsWriter
    from armcosim.scenario import load_scenario

    out = tmp_path / "run"
    out.mkdir()
    sink = ResultsWriter(out, flush_rows=1, flush_seconds=0.0)
    seen = []

    class Lines(Observer):
        def stepped(self, k, time, values):
            if sink.fd is not None:
                seen.append((out / "results.csv").read_text().count("\n"))

    system = resolve(load_scenario(write_scenario(decay(extra="rtol = 1e-4\natol = 1e-7\n")), fmu_path=[fmu_dir]))
    with Execution(system, observers=[Lines()], sink=sink, progress=False) as ex:
        ex.run()
    assert seen and seen[0] <= 2 and max(seen) >= 15, seen      # header + rows, growing while it ran


def test_the_same_scenario_gives_bit_identical_rows_and_estimates(fmu_dir, write_scenario):
    """Determinism: two runs of one adaptive scenario (steps chosen by the error, three tracks, FMU states
    saved and restored) give the same rows, steps and estimates, bit for bit."""
    p = write_scenario(decay(extra="rtol = 1e-5\natol = 1e-8\n", tail=events((0.5503, '"gain.k" = -1.0'))))
    a, b = run_scenario(p), run_scenario(p)
    assert a.data.tobytes() == b.data.tobytes()
    assert a.metadata["adaptive"]["steps"] == b.metadata["adaptive"]["steps"]
    assert a.metadata["adaptive"]["error_estimate"] == b.metadata["adaptive"]["error_estimate"]
