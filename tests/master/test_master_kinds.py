"""The master with FMI 3.0 co-simulation, model-exchange (FMI 2.0 and 3.0), early termination and String ports.

Oracles: the closed form of the bouncing ball (``ball_oracle.py``: parabolas between impacts,
independent of any solver), the C test FMUs' documented equations (``tools/testfmus/c/*.c`` headers), and
fmpy's own ``simulate_fmu`` for the early stop (``test_fmu_kinds.py``).

Tolerances: the master integrates the model-exchange ball with rtol = atol = 1e-10 and locates
the impacts by root finding, so the state after four impacts and a kick is within 1e-6 of the
closed form (measured: 1e-9 with CVode, 3e-14 with scipy DOP853).
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from subproc import report

import armcosim
from armcosim import cli
from armcosim.errors import ScenarioError, StepError

from ball_oracle import ball

pytestmark = pytest.mark.integration

BALL = """
[experiment]
stop = 3.0
step = 0.01
[components.ball]
fmu = "{fmu}"
{extra}
[components.ball.solver]
method = "{method}"
rtol = 1e-10
atol = 1e-10
"""


@pytest.mark.parametrize("fmu", ["Ball.fmu", "Ball3.fmu"])
@pytest.mark.parametrize("method", ["cvode", "scipy-DOP853"])
def test_model_exchange_ball_matches_the_closed_form(kinds_dir, write_scenario, fmu, method):
    res = armcosim.run_scenario(write_scenario(BALL.format(fmu=fmu, method=method, extra="")))
    d = res.data
    bounces, state_at = ball(3.0)
    # the state on the whole grid (through 4 impacts and the kick at 1.2 s)
    exact = np.array([state_at(t) for t in d["time"]])
    np.testing.assert_allclose(d["ball.h"], exact[:, 0], atol=1e-6)
    np.testing.assert_allclose(d["ball.v"], exact[:, 1], atol=1e-6)
    # each impact is counted in the communication interval that contains it
    for i, tb in enumerate(bounces, start=1):
        first = d["time"][np.argmax(d["ball.bounces"] >= i)]
        assert tb <= first < tb + 0.01 + 1e-12, (i, tb, first)
    # the time event at 1.2 s (on the grid) is handled at 1.2 s: the row at 1.2 shows it
    k = int(np.argmax(d["ball.kicked"] > 0))
    assert d["time"][k] == pytest.approx(1.2, abs=1e-12)
    me = res.metadata["model_exchange"]["ball"]
    assert me["state_events"] == 4 and me["time_events"] == 1 and me["method"] == method


def test_time_event_inside_a_communication_step(kinds_dir, write_scenario):
    extra = "parameters = { t_kick = 1.2345 }"
    res = armcosim.run_scenario(write_scenario(BALL.format(fmu="Ball.fmu", method="cvode", extra=extra)))
    _, state_at = ball(3.0, t_kick=1.2345)
    h, v = state_at(3.0)
    assert res.final("ball.h") == pytest.approx(h, abs=1e-6)
    assert res.final("ball.v") == pytest.approx(v, abs=1e-6)


MIX = """
[experiment]
stop = 1.0
step = 0.1
algorithm = "gauss-seidel"
[components.src]
fmu = "CSource.fmu"
parameters = { slope = 2.0 }
[components.a]
fmu = "AllTypes3.fmu"
[components.a.parameters]
k = 3.0
"u[1]" = 1.0
"u[3]" = -1.0
i8_in = -5
u8_in = 255
i16_in = -300
u16_in = 65534
i32_in = 7
u32_in = 4000000000
i64_in = 1099511627776
b_in = true
s_in = 'say "hi", x'
prefix = "p:"
e_in = 2
f32_in = 1.5
[components.g]
fmu = "CGain.fmu"
parameters = { k = 0.5 }
[components.s]
fmu = "Stopper.fmu"
parameters = { stop_time = 10.0, label = "L" }
[[connections]]
from = "src.y"
to = "a.u[2]"
[[connections]]
from = "a.y[2]"
to = "g.u"
[[connections]]
from = "a.s_out"
to = "s.note"
"""


def test_fmi3_cosimulation_mixed_with_fmi2_every_type_arrays_strings(kinds_dir, fmu_dir, write_scenario, tmp_path):
    res = armcosim.run_scenario(write_scenario(MIX), out=tmp_path / "run")
    d = res.data
    t = d["time"]
    np.testing.assert_array_equal(d["a.y[1]"], 3.0)
    np.testing.assert_allclose(d["a.y[2]"], 3.0 * 2.0 * t, rtol=1e-15)   # Gauss-Seidel: src first
    np.testing.assert_array_equal(d["a.y[3]"], -3.0)
    np.testing.assert_allclose(d["g.y"], 0.5 * 3.0 * 2.0 * t, rtol=1e-15)
    # x' = u[1] = 1 (explicit Euler, exact for a held input)
    np.testing.assert_allclose(d["a.x"], t, atol=1e-15)
    expect = {"a.f32_out": 0.75, "a.i8_out": -4, "a.u8_out": 0, "a.i16_out": -299, "a.u16_out": 65535,
              "a.i32_out": 8, "a.u32_out": 4000000001, "a.i64_out": 2 ** 40 + 1, "a.b_out": 0, "a.e_out": 2,
              "a.m[1,1]": 3.0, "a.m[1,2]": 6.0, "a.m[2,1]": 9.0}
    for col, x in expect.items():
        np.testing.assert_array_equal(d[col], x, err_msg=col)
    np.testing.assert_allclose(d["a.m[2,2]"], t, atol=1e-15)
    np.testing.assert_array_equal(d["a.steps"], np.arange(len(t)))
    assert set(d["a.s_out"]) == {'p:say "hi", x'} and set(d["s.echo"]) == {'L:p:say "hi", x'}
    meta = res.metadata["components"]
    assert meta["a"]["fmiVersion"] == "3.0" and meta["g"]["fmiVersion"] == "2.0"
    # Strings go to strings.csv, quoted (RFC 4180: embedded quotes doubled); results.csv is numbers only
    lines = (tmp_path / "run" / "strings.csv").read_text().splitlines()
    assert lines[0] == '"time","a.s_out","s.echo"' and lines[1] == '0.0,"p:say ""hi"", x","L:p:say ""hi"", x"'
    assert '"' not in "".join((tmp_path / "run" / "results.csv").read_text().splitlines()[1:])


def test_fmi3_cosimulation_start_values_and_ranges_are_validated(kinds_dir, write_scenario):
    bad = """
[experiment]
stop = 1.0
step = 0.1
[components.a]
fmu = "AllTypes3.fmu"
parameters = { i8_in = 300, u64_in = -1, f32_in = 1e39, e_in = "two", nope = 1 }
"""
    with pytest.raises(ScenarioError) as ei:
        armcosim.check_scenario(write_scenario(bad))
    text = str(ei.value)
    assert "i8_in" in text and "Int8 in [-128, 127], got 300" in text
    assert "UInt64 in [0, 18446744073709551615], got -1" in text
    assert "Float32" in text and "nope" in text and "e_in" in text
    assert "binaries/linux64" not in text


def test_clocks_are_refused_clearly(kinds_dir, write_scenario):
    sc = write_scenario("""
[experiment]
stop = 1.0
step = 0.1
[components.a]
fmu = "AllTypes3Clock.fmu"
""")
    with pytest.raises(ScenarioError) as ei:
        armcosim.check_scenario(sc)
    assert "declares clocks (tick)" in str(ei.value) and "basic FMI 3.0 co-simulation only" in str(ei.value)
    assert len(ei.value.problems) == 1


def test_interface_and_solver_are_checked(kinds_dir, fmu_dir, write_scenario):
    sc = write_scenario("""
[experiment]
stop = 1.0
step = 0.1
[components.b]
fmu = "Ball.fmu"
interface = "co-simulation"
parameters = { nope = 1.0 }
[components.c]
fmu = "CGain.fmu"
solver = { method = "cvode" }
[components.d]
fmu = "Ball3.fmu"
solver = { method = "rk4", rtol = -1, tol = 1 }
""")
    with pytest.raises(ScenarioError) as ei:
        armcosim.check_scenario(sc)
    text = str(ei.value)
    assert "Ball.fmu does not offer co-simulation; it offers model-exchange" in text
    assert "[components.b].parameters.nope" in text      # the wrong interface hides nothing else (issue 27)
    assert "[components.c].solver" in text and "only used for a model-exchange component" in text
    assert "[components.d].solver.method" in text and "[components.d].solver.rtol" in text
    assert "[components.d].solver.tol: unknown key" in text


STOP = """
[experiment]
stop = 1.0
step = 0.1
[components.s]
fmu = "Stopper.fmu"
parameters = {{ stop_time = 0.55, terminate = {terminate} }}
[components.a]
fmu = "AllTypes3.fmu"
"""


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "armcosim.cli", *args], capture_output=True, text=True, timeout=120)


def test_early_termination_ends_cleanly_at_the_last_successful_time(kinds_dir, write_scenario, tmp_path):
    sc = write_scenario(STOP.format(terminate="true"))
    done = _cli("run", str(sc), "--out", str(tmp_path / "r"))
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "s asked to terminate" in done.stdout
    meta = json.loads((tmp_path / "r" / "run.json").read_text())
    assert meta["status"] == "terminated" and meta["partial"] is False and meta["error"] is None
    assert meta["terminated"] == {"component": "s", "time": 0.55, "step_from": 0.5}
    from armcosim.results import load
    d = load(tmp_path / "r").data
    assert d["time"][-1] == pytest.approx(0.55, abs=1e-15) and d["s.y"][-1] == pytest.approx(0.55, abs=1e-15)
    assert len(d) == 7  # 0, 0.1, ..., 0.5 and the last successful time


def test_fmi3_terminate_simulation_ends_the_run(kinds_dir, write_scenario):
    res = armcosim.run_scenario(write_scenario("""
[experiment]
stop = 1.0
step = 0.1
[components.a]
fmu = "AllTypes3.fmu"
parameters = { stop_time = 0.55 }
"""))
    assert res.metadata["terminated"]["component"] == "a"
    assert res.time[-1] == pytest.approx(0.6, abs=1e-12) and res.final("a.steps") == 6
    assert not res.partial


def test_discard_without_termination_is_a_clear_error(kinds_dir, write_scenario, tmp_path):
    sc = write_scenario(STOP.format(terminate="false"))
    done = _cli("run", str(sc), "--out", str(tmp_path / "r"))
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert "fmi2DoStep" in done.stderr and "returned discard" in done.stderr
    assert "without asking to terminate" in done.stderr
    meta = json.loads((tmp_path / "r" / "run.json").read_text())
    assert meta["partial"] is True and meta["status"] == "failed"


@pytest.mark.parametrize("name", ["AllTypes3", "AllTypes3Clock", "Ball", "Ball3", "Stopper"])
def test_inspect_every_kind(kinds_dir, name):
    done = _cli("inspect", str(kinds_dir / f"{name}.fmu"))
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert f"{name}.fmu: FMI " in done.stdout
    if name.startswith("Ball"):
        assert "model exchange: 2 continuous states, 1 event indicators" in done.stdout
    if name == "AllTypes3Clock":
        assert "note: " in done.stdout and "declares clocks" in done.stdout
    if name == "AllTypes3":
        assert "Integer (UInt64)" in done.stdout and "m[2,2]" in done.stdout


def test_validate_and_run_every_kind_from_the_cli(kinds_dir, write_scenario, tmp_path):
    for fmu in ("Ball.fmu", "Ball3.fmu"):
        sc = write_scenario(BALL.format(fmu=fmu, method="cvode", extra=""), name=f"{fmu}.toml")
        v = _cli("validate", str(sc))
        r = _cli("run", str(sc), "--out", str(tmp_path / fmu), "--quiet")
        assert v.returncode == 0 and r.returncode == 0, report(v) + "\n" + report(r)


def test_ssp_with_fmi3_components_runs_as_the_scenario(kinds_dir, fmu_dir, write_scenario, tmp_path):
    sc = write_scenario(MIX)
    done = _cli("export-ssp", str(sc), "-o", str(tmp_path / "mix.ssp"))
    assert done.returncode == 0, done.stderr
    direct = armcosim.run_scenario(sc).data
    via_ssp = armcosim.run_scenario(tmp_path / "mix.ssp").data
    assert direct.dtype.names == via_ssp.dtype.names
    for n in direct.dtype.names:
        assert list(direct[n]) == list(via_ssp[n]), n


@pytest.mark.parametrize("fmu", ["Ball.fmu", "Ball3.fmu"])
def test_model_exchange_fmu_state_round_trip(kinds_dir, write_scenario, fmu):
    """Oracle: the FMU itself. Take the state at 0.4 s, run to 1.5 s (an impact and the kick),
    restore, run again: the same outputs bit for bit."""
    from ctypes import c_double, c_int
    from armcosim.master import Execution, resolve
    from armcosim.scenario import load_scenario
    system = resolve(load_scenario(write_scenario(BALL.format(fmu=fmu, method="cvode", extra=""))))
    with Execution(system) as ex:
        c = ex._comps[0]
        ad = c.adapter
        assert c.info.can_get_set_state
        fn = ad.fn
        assert fn["fmi2SetupExperiment"](None, c_int(0), c_double(0), c_double(0.0), c_int(1), c_double(3.0)) == 0
        assert fn["fmi2EnterInitializationMode"](None) == 0 and fn["fmi2ExitInitializationMode"](None) == 0
        c.state = "initialized"
        ks = [c.info.variables[n].vr for n in ("h", "v", "bounces", "kicked")]

        def run(k0, k1):
            out = []
            for k in range(k0, k1):
                assert fn["fmi2DoStep"](None, c_double(0.01 * k), c_double(0.01), c_int(1)) == 0
                out.append(ad.read(ks))
            return out
        run(0, 40)
        st = ad.get_state()
        first = run(40, 150)
        ad.set_state(st)
        again = run(40, 150)
        assert first == again
        assert first[-1][2] == 2 and first[-1][3]  # two impacts and the kick on the way


def test_inspect_scheduled_execution_only(kinds_dir, tmp_path, capsys):
    """An FMI 3.0 FMU for scheduled execution only (as the Reference FMU Clocks): one problem, no contradiction
    ("does not offer co-simulation; it offers neither ..."), no empty location ("- : ")."""
    import zipfile
    src, fmu = kinds_dir / "Ball3.fmu", tmp_path / "Sched.fmu"
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(fmu, "w") as zo:
        for it in zi.infolist():
            data = zi.read(it.filename)
            if it.filename == "modelDescription.xml":
                data = data.replace(b"<ModelExchange", b"<ScheduledExecution")
                assert b"<CoSimulation" not in data and b"<ScheduledExecution" in data
            zo.writestr(it, data)
    assert cli.main(["inspect", str(fmu)]) == 2
    err = capsys.readouterr().err
    assert "Sched.fmu offers neither co-simulation nor model exchange (only scheduled execution)" in err, err
    assert "- : " not in err and "does not offer" not in err, err
