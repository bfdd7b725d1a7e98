"""Limits checked before a run (issue 15 items 3 and 6): integer ranges, huge Reals, steps, memory."""
from __future__ import annotations

import pytest

from armcosim.cli import main
from armcosim.errors import ScenarioError
from armcosim.master import check_scenario
from armcosim.master.limits import check_limits
from testfmus.scenarios import scenario, source_into

pytestmark = [pytest.mark.fmu]

PY = """
[experiment]
stop = 1.0
step = 0.1
[components.py]
fmu = "AmMasterTestSlave.fmu"
"""



@pytest.mark.parametrize("value, arrives_as", [(4294967296, 0), (4294967297, 1), (-2 ** 31 - 1, 2 ** 31 - 1)])
def test_integer_outside_fmi2_int32_is_refused_not_wrapped(fmu_dir, write_scenario, capsys, value, arrives_as):
    """``--set plant.n_substeps=4294967296`` validated and the FMU received 0 (C int wrap-around)."""
    assert (value + 2 ** 31) % 2 ** 32 - 2 ** 31 == arrives_as       # what a 32-bit C int would receive
    path = write_scenario(PY)
    assert main(["validate", str(path), "--set", f"py.count={value}"]) == 2
    err = capsys.readouterr().err
    assert f"override py.count: expected an integer, got {value}: outside the range of the FMI Integer type " \
           f"[-2147483648, 2147483647]" in err, err
    assert main(["validate", str(path), "--set", f"py.count={2 ** 31 - 1}"]) == 0


def test_real_given_as_a_400_digit_integer_is_one_problem(fmu_dir, write_scenario, capsys):
    path = write_scenario(source_into(stop=1.0, step=0.1))
    assert main(["validate", str(path), "--set", "src.slope=" + "9" * 400]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "too large for a 64-bit float" in err and "an integer of 400 digits" in err


def test_a_recording_that_cannot_fit_is_refused_with_the_numbers(fmu_dir, write_scenario, capsys):
    """step 1e-12 over 37 s validated, then ``MemoryError: 37.1 TiB``."""
    path = write_scenario(source_into(stop=37.0, step=1e-12))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "3.7e+13 steps of 1e-12 s record 3.7e+13 rows x 5 columns = about 2.63 PiB in memory" in err, err
    # issue 25: the advice named '[output].interval', a key that does not exist
    assert "record less often ([output] output_interval, now 1e-12 s = every 1 steps)" in err, err
    assert "Traceback" not in err
    # time + src.y, src.steps, src.odd, int.y; (1000 // 1 + 2) rows x 5 columns x 16 B = 80160 B = 78.3 KiB
    system = check_scenario(write_scenario(source_into(stop=1.0, step=0.001), "small.toml"))
    check_limits(system, memory=10 ** 6)
    with pytest.raises(ScenarioError, match=r"1002 rows x 5 columns = about 78.3 KiB in memory, more than 50% "
                                            r"of the 97.7 KiB available"):
        check_limits(system, memory=100_000)


def test_step_below_float_time_resolution_is_refused(fmu_dir, write_scenario):
    # 2**21 steps of 2**-21 s from t = 1e9 s: exact ratio, but the ulp of 1e9 is 1.19e-7 s = 1/4 step
    path = write_scenario(scenario(start="1e9", stop=1e9 + 1, step=2.0 ** -21,
                                   components={"src": "CSource.fmu", "int": "CIntegrator.fmu"},
                                   connections=[("src.y", "int.u")]))
    with pytest.raises(ScenarioError, match=r"below the resolution of float64 time near t = 1e\+09 s"):
        check_scenario(path)
