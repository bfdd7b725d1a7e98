"""The C test FMUs of other kinds, checked through fmpy (a host nobody here wrote) against closed forms.

These prove the test FMUs themselves right, so the master's tests (``test_master_kinds.py``) can
trust them.  fmpy integrates the model-exchange ball with CVode at rtol 1e-10; its event
location is then good to about 1e-7 s, so bounce times are checked to 1e-6 s and the state at
the end (after four bounces and the kick) to 1e-6.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from ball_oracle import ball
from testfmus import KINDS

pytestmark = pytest.mark.fmu


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_fmpy_validate_is_clean(kinds_dir, kind):
    name = KINDS[kind][5]
    assert list(validate_fmu(str(kinds_dir / f"{name}.fmu"))) == []


@pytest.mark.parametrize("name", ["Ball", "Ball3"])
def test_ball_events_match_the_closed_form(kinds_dir, name):
    r = simulate_fmu(str(kinds_dir / f"{name}.fmu"), stop_time=3.0, output_interval=0.01, relative_tolerance=1e-10)
    bounces, state_at = ball(3.0)
    assert len(bounces) == 4 and bounces[0] == pytest.approx(math.sqrt(2 / 9.81), abs=1e-15)
    # fmpy records a row just before and just after each event: the count steps at the event time
    steps = np.flatnonzero(np.diff(r["bounces"]))
    got = r["time"][steps + 1]
    np.testing.assert_allclose(got, bounces, atol=1e-6)
    h, v = state_at(3.0)
    assert r["h"][-1] == pytest.approx(h, abs=1e-6)
    assert r["v"][-1] == pytest.approx(v, abs=1e-6)
    assert bool(r["kicked"][-1]) and not bool(r["kicked"][0])


def test_alltypes3_every_type_and_array_through_fmpy(kinds_dir):
    path = str(kinds_dir / "AllTypes3.fmu")
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    from fmpy import extract
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="AllTypes3", instanceName="a")
    fmu.instantiate()
    try:
        fmu.enterInitializationMode(startTime=0.0)
        fmu.setFloat64([vr["k"], vr["u"]], [3.0, 1.0, -2.0, 0.5])
        fmu.setFloat32([vr["f32_in"]], [3.0])
        fmu.setInt8([vr["i8_in"]], [126]); fmu.setUInt8([vr["u8_in"]], [255])
        fmu.setInt16([vr["i16_in"]], [-7]); fmu.setUInt16([vr["u16_in"]], [7])
        fmu.setInt32([vr["i32_in"]], [-100000]); fmu.setUInt32([vr["u32_in"]], [4000000000])
        fmu.setInt64([vr["i64_in"], vr["e_in"]], [2 ** 40, 3]); fmu.setUInt64([vr["u64_in"]], [2 ** 63])
        fmu.setBoolean([vr["b_in"]], [True])
        fmu.setString([vr["s_in"]], ["hello"])
        fmu.exitInitializationMode()
        for k in range(4):
            fmu.doStep(currentCommunicationPoint=0.25 * k, communicationStepSize=0.25)
        assert fmu.getFloat64([vr["y"]], nValues=3) == [3.0, -6.0, 1.5]
        assert fmu.getFloat64([vr["x"]]) == [1.0]                       # integral of u[1] = 1 over 1 s
        assert fmu.getFloat64([vr["m"]], nValues=4) == [3.0, 6.0, 9.0, 1.0]
        assert fmu.getFloat32([vr["f32_out"]]) == [1.5]
        assert fmu.getInt8([vr["i8_out"]]) == [127] and fmu.getUInt8([vr["u8_out"]]) == [0]  # uint8 wraps
        assert fmu.getInt16([vr["i16_out"]]) == [-6] and fmu.getUInt16([vr["u16_out"]]) == [8]
        assert fmu.getInt32([vr["i32_out"], vr["steps"]]) == [-99999, 4]
        assert fmu.getUInt32([vr["u32_out"]]) == [4000000001]
        assert fmu.getInt64([vr["i64_out"], vr["e_out"]]) == [2 ** 40 + 1, 3]
        assert fmu.getUInt64([vr["u64_out"]]) == [2 ** 63 + 1]
        assert fmu.getBoolean([vr["b_out"]]) == [False]
        assert fmu.getString([vr["s_out"]]) == ["got hello"]
        # FMU state: take one, step on, restore: back to the stored values
        st = fmu.getFMUState()
        fmu.doStep(currentCommunicationPoint=1.0, communicationStepSize=0.5)
        assert fmu.getFloat64([vr["x"]]) == [1.5]
        fmu.setFMUState(st)
        assert fmu.getFloat64([vr["x"]]) == [1.0]
        fmu.freeFMUState(st)
        fmu.terminate()
    finally:
        fmu.freeInstance()


def test_alltypes3_asks_to_terminate_at_stop_time(kinds_dir):
    r = simulate_fmu(str(kinds_dir / "AllTypes3.fmu"), stop_time=1.0, output_interval=0.1,
                     start_values={"stop_time": 0.55})
    assert r["time"][-1] == pytest.approx(0.6, abs=1e-12)  # the step that reaches 0.55 completes, then stops
    assert r["steps"][-1] == 6


def test_stopper_ends_at_last_successful_time_in_fmpy(kinds_dir):
    r = simulate_fmu(str(kinds_dir / "Stopper.fmu"), stop_time=1.0, output_interval=0.1,
                     start_values={"stop_time": 0.55})
    assert r["time"][-1] == pytest.approx(0.55, abs=1e-12)
    assert r["y"][-1] == pytest.approx(0.55, abs=1e-12)
