"""One vector rule for scenario files, --set, events and sweeps (issue 15 item 7).

A scalar applies to every element; a list must have the vector's length; a vector and one
of its elements set in the same place is an error (an override replaces the file's value).
Checked on the built AdaptiveComputedTorque FMU (kp, kv, gamma0 ... are 2-vectors).
"""
from __future__ import annotations

import pytest

from armcosim.errors import ScenarioError
from armcosim.master import check_scenario
from testfmus.scenarios import events

pytestmark = [pytest.mark.fmu, pytest.mark.integration]


def _starts(system, prefix: str) -> dict[str, float]:
    return {v.name: x for v, x, _ in system.component("controller").start_values if v.name.startswith(prefix)}


@pytest.fixture
def case1(fmu_dir, scenarios_dir, tmp_path):
    text = (scenarios_dir / "fotouhi_case1.toml").read_text()

    def write(extra_params: str = "", extra: str = "") -> str:
        t = text.replace("[components.controller.parameters]\n",
                         "[components.controller.parameters]\n" + extra_params, 1) + extra
        p = tmp_path / "case.toml"
        p.write_text(t)
        return p
    return write


def test_a_scalar_applies_to_every_element(case1):
    path = case1()
    scalar = check_scenario(path, set={"controller.kp": 100.0})
    listed = check_scenario(path, set={"controller.kp": [100.0, 100.0]})
    assert _starts(scalar, "kp[") == _starts(listed, "kp[") == {"kp[1]": 100.0, "kp[2]": 100.0}
    # an element override keeps the file's other element
    one = check_scenario(path, set={"controller.kp[2]": 50.0})
    assert _starts(one, "kp[") == {"kp[1]": 225.0, "kp[2]": 50.0}


def test_a_list_must_have_the_vectors_length(case1):
    """``kp = [100.0]`` used to set only kp[1], silently."""
    with pytest.raises(ScenarioError) as err:
        check_scenario(case1(), set={"controller.kp": [100.0]})
    assert ("override controller.kp: a list of 1 value for 'kp', which has 2 elements in "
            "AdaptiveComputedTorque.fmu (kp[1], kp[2]); expected 2 values, or one number for every element"
            ) in str(err.value)
    with pytest.raises(ScenarioError, match="a list of 3 values for 'kp'"):
        check_scenario(case1(), set={"controller.kp": [1.0, 2.0, 3.0]})


def test_a_vector_and_its_element_in_one_place_is_an_error(case1):
    """``kp = [..]`` together with ``"kp[1]" = 100``: the last one used to win."""
    path = case1(extra_params='"kp[1]" = 100.0\n')
    with pytest.raises(ScenarioError) as err:
        check_scenario(path)
    # issue 25: the list was named by its element ('kp[1]' is also set by ...parameters.kp[1]: itself)
    assert "'kp[1]' is also set by [components.controller].parameters.kp (the whole vector); set the " \
           "vector or its element, not both" in str(err.value)
    with pytest.raises(ScenarioError, match="set the vector or its element, not both"):
        check_scenario(case1(), set={"controller.kv": 3.0, "controller.kv[1]": 2.0})


def test_two_events_at_one_time_on_one_variable_are_an_error(case1):
    path = case1(extra=events((1.0, '"plant.m_b" = 2.0'), (1.0, '"plant.m_b" = 3.0')))
    with pytest.raises(ScenarioError) as err:
        check_scenario(path)
    assert "plant.m_b is also set at t = 1 s by [[events]] #1" in str(err.value)
    assert "merge them" in str(err.value)


@pytest.mark.parametrize("source, target, n_src, n_tgt", [
    ("controller.p_hat", "plant.tau", 10, 2),       # a longer source vector
    ("plant.tip_y", "controller.phi", 1, 2),        # a shorter one (a scalar into a 2-vector)
    ("controller.tau", "plant.tau[1]", 2, 1),       # a vector into one element
])
def test_a_connection_of_vectors_of_different_lengths_is_an_error(case1, source, target, n_src, n_tgt):
    """Either direction is refused with both counts named: a longer source is never cut to the
    target's length (p_hat[1..2] into tau[1..2] would run, silently wrong)."""
    extra = f'\n[[connections]]\nfrom = "{source}"\nto = "{target}"\n'
    with pytest.raises(ScenarioError) as err:
        check_scenario(case1(extra=extra))
    text = str(err.value)
    assert f"'{source}' has {n_src} element(s)" in text and f"has {n_tgt} (" in text
    assert "expected the same number" in text


@pytest.mark.parametrize("values", [[100.0], [100.0, 100.0, 100.0]])
def test_a_list_longer_or_shorter_than_the_vector_is_an_error(case1, values):
    with pytest.raises(ScenarioError) as err:
        check_scenario(case1(), set={"controller.kp": values})
    assert (f"override controller.kp: a list of {len(values)} value{'s' if len(values) > 1 else ''} for 'kp', "
            "which has 2 elements in AdaptiveComputedTorque.fmu (kp[1], kp[2]); expected 2 values") in str(err.value)
