"""Failures while running: one message (component, variable, time, FMU log), partial results, cleanup."""
from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from armcosim import run_scenario
from armcosim.cli import main
from armcosim.errors import StepError
from armcosim.master import Execution, Observer, check_scenario
from testfmus.scenarios import scenario

pytestmark = [pytest.mark.fmu, pytest.mark.integration]

FAILING = """
[experiment]
stop = 1.0
step = 0.1
[components.src]
fmu = "CSource.fmu"
parameters = {{ {params} }}
[components.int]
fmu = "CIntegrator.fmu"
[[connections]]
from = "src.y"
to = "int.u"
"""


def test_fmu_error_status_stops_with_one_message_and_partial_result(fmu_dir, write_scenario, tmp_path):
    path = write_scenario(FAILING.format(params="fail_time = 0.5"))
    with pytest.raises(StepError) as err:
        run_scenario(path, out=tmp_path / "run")
    e = err.value
    assert (e.component, e.status, e.variable) == ("src", "error", None)
    assert e.time == pytest.approx(0.5)
    msg = str(e)
    assert msg.startswith("src: fmi2DoStep(t=0.5, h=0.1) returned error at t = 0.5 s.")
    assert "FMU log: [ok] instantiated src | [error] simulated failure in step from t=0.5 to t=0.6 (fail_time=0.5)" in msg
    assert "\n" not in msg  # one paragraph
    res = e.result
    assert res.partial and res.error == msg
    np.testing.assert_allclose(res["time"], np.arange(6) * 0.1, atol=1e-15)  # t_0 .. t_5 were complete
    meta = json.loads((tmp_path / "run" / "run.json").read_text())
    assert meta["partial"] is True and meta["status"] == "failed" and meta["error"] == msg
    assert (tmp_path / "run" / "results.csv").read_text().count("\n") == 1 + 6


def test_cli_run_failure_exit_1_no_traceback(fmu_dir, write_scenario, tmp_path, capsys):
    path = write_scenario(FAILING.format(params="fail_time = 0.5"))
    code = main(["run", str(path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1
    assert "Traceback" not in err
    assert "armcosim run: error: src: fmi2DoStep(t=0.5, h=0.1) returned error at t = 0.5 s." in err
    assert f"partial results (6 rows, last t = 0.5 s) written to {tmp_path / 'o'}/" in err
    with pytest.raises(StepError):
        main(["run", str(path), "--out", str(tmp_path / "o"), "--overwrite", "--debug"])


def test_non_finite_output_names_variable_and_time(fmu_dir, write_scenario):
    path = write_scenario(FAILING.format(params="nan_time = 0.3"))
    with pytest.raises(StepError) as err:
        run_scenario(path)
    e = err.value
    assert (e.component, e.variable, e.status) == ("src", "y", "non-finite")
    assert e.time == pytest.approx(0.3)
    assert str(e).startswith("src: output y is nan (non-finite) at t = 0.3 s.")
    assert e.result.partial
    assert np.isnan(e.result["src.y"][-1]) and e.result["time"][-1] == pytest.approx(0.3)


def test_python_slave_exception_text_reaches_the_user(fmu_dir, write_scenario, caplog):
    path = write_scenario(scenario(stop=1.0, step=0.1,
                                   components={"py": ("AmMasterTestSlave.fmu",
                                                      'fail_at = 0.35, label = "hello", count = 2, flag = true'),
                                               "src": "CSource.fmu"},
                                   connections=[("src.y", "py.u")]))
    with caplog.at_level(logging.DEBUG, logger="armcosim.fmu"):
        with pytest.raises(StepError) as err:
            run_scenario(path)
    e = err.value
    msg = str(e)
    assert e.component == "py" and e.status == "fatal" and e.time == pytest.approx(0.4)
    assert "The Python slave raised ZeroDivisionError: division by zero (in am_master_test_slave.py line" in msg
    assert "about to fail at t=0.4" in msg  # the slave's own log message
    # String, Integer and Boolean parameters were set (the slave logged them at initialisation)
    assert any("label=hello count=2 flag=True" in r.getMessage() for r in caplog.records)
    # the slave computes y in do_step from the u held over the step: y(t_k+1) = u(t_k) + count + flag;
    # at t_0 its exit_initialization_mode saw u set during initialisation
    y, u = e.result["py.y"], e.result["src.y"]
    assert y[0] == u[0] + 3.0
    np.testing.assert_allclose(y[1:], u[:-1] + 3.0, rtol=1e-15)


def test_every_fmu_freed_on_error_and_on_interrupt(fmu_dir, write_scenario):
    system = check_scenario(write_scenario(FAILING.format(params="fail_time = 0.5")))
    ex = Execution(system)
    with pytest.raises(StepError):
        with ex:
            ex.run()
    assert [c.state for c in ex._comps] == ["freed", "freed"]

    class Interrupt(Observer):
        def started(self, system, *, columns): pass
        def stepped(self, k, time, values):
            if k == 3:
                raise KeyboardInterrupt
        def finished(self, status): self.status = status

    obs = Interrupt()
    system = check_scenario(write_scenario(FAILING.format(params="offset = 0.0"), name="ok.toml"))
    ex = Execution(system, observers=[obs])
    with pytest.raises(KeyboardInterrupt):
        with ex:
            ex.run()
    assert [c.state for c in ex._comps] == ["freed", "freed"]
    assert obs.status == "interrupted" and ex.result.partial and len(ex.result.data) == 4


def test_execution_lifecycle_out_of_order_raises(fmu_dir, write_scenario):
    system = check_scenario(write_scenario(FAILING.format(params="offset = 0.0")))
    ex = Execution(system)
    with pytest.raises(RuntimeError, match="inside 'with Execution"):
        ex.run()
    with ex:
        ex.run()
        with pytest.raises(RuntimeError, match="once"):
            ex.run()
