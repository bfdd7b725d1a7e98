"""The Fotouhi paper code reads the scenario through the one reader (``armcosim.load_scenario``).

The reference, the figures' true-value curves and ``scripts/fotouhi_cases.py`` build their
inputs from the same :class:`~armcosim.scenario.Scenario` object, and the true parameter
values across events are worked out in one place (``metrics.true_values``). Expectations
here are written out by hand from the scenario text (no tolerance: these are copied
values, not computed ones).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import armcosim
from armcosim.papers.fotouhi1999 import reference
from armcosim.papers.fotouhi1999.metrics import true_values


@pytest.mark.unit
def test_true_values_own_and_any_intervals():
    initial = {"m_a": 4.0, "m_b": 2.0, "m1": 0.0}
    events = [(2.0, "m_b", 3.0), (2.0, "g", 9.0), (5.0, "m_a", 4.5), (7.0, "m_b", 2.0)]
    own = true_values(initial, events, ("m_a", "m_b"), t0=0.0)
    assert own == {"m_a": [(0.0, 4.0), (5.0, 4.5)], "m_b": [(0.0, 2.0), (2.0, 3.0), (7.0, 2.0)]}
    every = true_values(initial, events, ("m_a", "m_b"), t0=0.0, split="any")
    # an interval starts at each mass event; the mass not set keeps its value
    assert every == {"m_a": [(0.0, 4.0), (2.0, 4.0), (5.0, 4.5), (7.0, 4.5)],
                     "m_b": [(0.0, 2.0), (2.0, 3.0), (5.0, 3.0), (7.0, 2.0)]}
    with pytest.raises(ValueError, match="split"):
        true_values(initial, events, ("m_a",), t0=0.0, split="every")


@pytest.mark.fmu
def test_setup_from_a_file_and_from_the_scenario_are_the_same(fmu_dir, scenarios_dir):
    path = scenarios_dir / "fotouhi_case4a.toml"
    a = reference.load_setup(path, fmu_path=fmu_dir, stop=7.0)
    b = reference.load_setup(armcosim.load_scenario(path, fmu_path=[fmu_dir], stop=7.0))
    assert (a.plant, a.trajectory, a.controller, a.events, a.names) == \
        (b.plant, b.trajectory, b.controller, b.events, b.names)
    assert (a.start, a.stop, a.step) == (0.0, 7.0, 0.001)
    # case 4a: m_b 2 -> 2 at 6.283 s (the events after the overridden stop are not applied, as
    # in the co-simulation); defaults the file does not set come from the modelDescription
    assert a.events == [(6.283, "plant", "m_b", 2.0)]     # the controller follows by its parameter connection
    assert a.plant["fv[1]"] == 0.0 and a.controller["kp[1]"] == 225.0
    with pytest.raises(TypeError, match="scenario file"):
        reference.load_setup(armcosim.load_scenario(path, fmu_path=[fmu_dir]), stop=1.0)


@pytest.mark.fmu
def test_a_scalar_for_a_vector_sets_every_element_as_the_master_does(fmu_dir, scenarios_dir, tmp_path):
    text = (scenarios_dir / "fotouhi_case1.toml").read_text()
    assert "kp = [225.0, 225.0]" in text
    changed = tmp_path / "case1_kp.toml"
    changed.write_text(text.replace("kp = [225.0, 225.0]", "kp = 100.0"))
    setup = reference.load_setup(changed, fmu_path=fmu_dir)
    assert (setup.controller["kp[1]"], setup.controller["kp[2]"]) == (100.0, 100.0)
    assert "kp" not in setup.controller
    system = armcosim.resolve(armcosim.load_scenario(changed, fmu_path=[fmu_dir]))
    given = {var.name: value for var, value, _ in system.component("controller").start_values}
    assert (given["kp[1]"], given["kp[2]"]) == (100.0, 100.0)


@pytest.mark.fmu
def test_true_value_curves_come_from_the_run_not_from_defaults(fmu_dir, scenarios_dir, tmp_path):
    """A plant whose payload the scenario does not set: the curve's start value is the
    modelDescription's (formerly a hard-coded 4.0 / 2.0), the event's value after 0.2 s."""
    from armcosim.papers.fotouhi1999 import figures
    text = (scenarios_dir / "fotouhi_case1.toml").read_text()
    assert "m_a = 4.0\n" in text
    changed = tmp_path / "case1_ma.toml"
    changed.write_text(text.replace("m_a = 4.0\n", "") + '\n[[events]]\ntime = 0.2\nset = { "plant.m_b" = 2.5 }\n')
    run = tmp_path / "run"
    armcosim.run_scenario(changed, stop=0.3, fmu_path=[fmu_dir], out=run)
    default_ma = reference.load_setup(changed, fmu_path=fmu_dir).plant["m_a"]
    curves = figures._true_value_curves(run, [])
    t = np.array([0.0, 0.1, 0.2, 0.3])
    assert curves["p_hat[1]"](t).tolist() == [default_ma] * 4
    assert curves["p_hat[2]"](t).tolist() == [2.0, 2.0, 2.5, 2.5]
    assert not math.isnan(default_ma)
