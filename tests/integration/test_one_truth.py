"""One truth (issue 24, finding 2): the true payload lives in the plant (its parameters and
events); the controller's ``p_true`` takes it through a connection from a parameter to a
parameter, so ``e_Phi``, the sweep column ``final:controller.e_Phi`` and the figures follow
``--set plant.m_b`` and payload events.

Oracles, both independent of the controller's ``p_true``: the value the test sets (``e_Phi =
sum (p_k - p_hat_k)^2 / gamma_k`` of eq. (17) with the plant's p and the controller's recorded
p_hat, gamma), and the monolithic scipy reference, which takes the truth from the plant.
On the built FMUs.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import armcosim
from armcosim import api
from armcosim.errors import ScenarioError, ScenarioWarning
from armcosim.master import check_scenario
from armcosim.papers.fotouhi1999 import reference
from armcosim.papers.fotouhi1999.sweep_metrics import sweep_metrics

pytestmark = [pytest.mark.integration]

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "fotouhi_case1.toml"
CASE4A = ROOT / "scenarios" / "fotouhi_case4a.toml"


def _eq17(data, truth):
    """e_Phi of eq. (17) from the recorded estimates and gains and the given true values
    (``truth``: per slot a value or an array over the rows)."""
    return sum((np.asarray(p) - data[f"controller.p_hat[{k}]"]) ** 2 / data[f"controller.gamma[{k}]"]
               for k, p in ((1, truth[0]), (2, truth[1])))


def _agrees_with_reference(d, scenario, *, wrong_truth, event_times=()):
    """e_Phi against the monolithic reference, whose truth is the plant's.

    sqrt(e_Phi) is the Gamma^-1-weighted norm of p - p_hat, so by the triangle inequality
    |sqrt(e_co) - sqrt(e_ref)| <= ||p_hat_co - p_hat_ref|| (same p, same gamma): the bound is
    the O(h) distance of the estimates themselves, whatever the size of e_Phi. A wrong truth
    adds ||p - p_wrong|| (0.02 to 0.03 here), far above that bound. The row of an event's
    time is left out: the master records it after the event (docs/scenario-format.md,
    "Events"), the reference samples it at the end of the segment before.
    """
    setup = reference.load_setup(scenario)
    ref = reference.columns(reference.simulate(setup), setup)
    assert np.array_equal(ref["time"], d["time"])
    gap = np.sqrt(sum((d[f"controller.p_hat[{k}]"] - ref[f"controller.p_hat[{k}]"]) ** 2
                      / d[f"controller.gamma[{k}]"] for k in (1, 2)))
    co, rf = np.sqrt(d["controller.e_Phi"]), np.sqrt(ref["controller.e_Phi"])
    keep = ~np.isin(np.round(d["time"], 9), np.round(event_times, 9))
    assert np.all((np.abs(co - rf) <= gap + 1e-12)[keep]), float(np.max((np.abs(co - rf) - gap)[keep]))
    wrong = np.sqrt(_eq17(d, wrong_truth))      # (the norms may cross on the way: compare at the end)
    assert abs(wrong[-1] - rf[-1]) > 10 * gap[-1], "the test could not tell the wrong truth"


def test_readme_example_gives_the_plants_e_phi(fmu_dir):
    # README.md / docs/api.md: with_parameters(sc, {"plant.m_b": 2.5}) at stop = 2 s
    sc = armcosim.with_experiment(armcosim.load_scenario(CASE1), stop=2.0)
    heavy = armcosim.with_parameters(sc, {"plant.m_b": 2.5})
    res = armcosim.run_scenario(heavy, progress=False)
    d = res.data
    right = _eq17(d, (4.0, 2.5))
    # the same formula on the same recorded values: only rounding apart (pow vs **, order)
    np.testing.assert_allclose(d["controller.e_Phi"], right, rtol=1e-12, atol=1e-18)
    # what the old duplicated p_true[2] = 2.0 gave: far outside that tolerance (fails on old code)
    wrong = _eq17(d, (4.0, 2.0))
    assert abs(wrong[-1] - right[-1]) > 0.5 * right[-1]
    # the monolithic reference (truth from the plant's m_b): see _agrees_with_reference
    _agrees_with_reference(d, heavy, wrong_truth=(4.0, 2.0))


def test_payload_events_are_followed(fmu_dir):
    # case 4a: m_b 3 -> 2 at t = 6.283 s (plant event only; the controller's p_true follows)
    sc = armcosim.with_experiment(armcosim.load_scenario(CASE4A), stop=7.0)
    d = armcosim.run_scenario(sc, progress=False).data
    m_b = np.where(d["time"] >= 6.283 - 1e-12, 2.0, 3.0)
    np.testing.assert_allclose(d["controller.e_Phi"], _eq17(d, (4.0, m_b)), rtol=1e-12, atol=1e-18)
    _agrees_with_reference(d, sc, wrong_truth=(4.0, 3.0), event_times=[6.283])


def test_docs_sweep_example_column_follows_each_drawn_payload(fmu_dir, tmp_path):
    # docs/scenario-format.md: "plant.m_b" = "normal(2,0.1)x8", short runs
    res = api.sweep(CASE1, {"plant.m_b": "normal(2,0.1)x8"}, stop=0.2, workers=0, progress=False)
    rows = res.rows
    assert len(rows) == 8 and all(r["status"] == "ok" for r in rows)
    assert len({r["plant.m_b"] for r in rows}) == 8
    for r in rows:
        # gamma is constant (alpha = 0): gamma0 = (400, 180)
        want = (4.0 - r["final:controller.p_hat[1]"]) ** 2 / 400.0 + \
               (r["plant.m_b"] - r["final:controller.p_hat[2]"]) ** 2 / 180.0
        assert r["final:controller.e_Phi"] == pytest.approx(want, rel=1e-9), r


def test_without_the_connection_e_phi_is_unavailable_not_wrong(fmu_dir, tmp_path):
    # a plant that offers no payload parameter: no connection gives the controller the truth
    text = CASE1.read_text()
    for k, src in ((1, "m_a"), (2, "m_b")):
        text = text.replace(f'[[connections]]\nfrom = "plant.{src}"\nto = "controller.p_true[{k}]"\n', "")
    path = tmp_path / "foreign.toml"
    path.write_text(text)
    with pytest.warns(ScenarioWarning, match=r"controller\.p_true\[1\], controller\.p_true\[2\] not connected "
                                             r"to the plant's parameters .* e_Phi is unavailable"):
        system = check_scenario(path, stop=0.05)
    assert system.parameter_links == ()
    res = armcosim.run_scenario(path, stop=0.05, out=tmp_path / "run", progress=False)
    metrics = sweep_metrics(res, system)
    assert math.isnan(metrics["final:controller.e_Phi"])
    assert not math.isnan(metrics["final:controller.p_hat[2]"])
    assert json.loads((tmp_path / "run" / "run.json").read_text())["parameter_connections"] == []
    from armcosim.papers.fotouhi1999.figures import _ephi_note
    note = _ephi_note(tmp_path / "run", list(res.data.dtype.names))
    assert note and "controller.p_true[1], controller.p_true[2] not connected" in note
    # and the shipped scenario records its connections
    wired = armcosim.run_scenario(CASE1, stop=0.01, out=tmp_path / "wired", progress=False)
    assert json.loads((tmp_path / "wired" / "run.json").read_text())["parameter_connections"] == [
        {"from": "plant.m_a", "to": "controller.p_true[1]"}, {"from": "plant.m_b", "to": "controller.p_true[2]"}]
    assert _ephi_note(tmp_path / "wired", list(wired.data.dtype.names)) is None


def test_the_truth_is_stated_once(fmu_dir, tmp_path):
    text = CASE1.read_text()

    def check(new_text):
        p = tmp_path / "t.toml"
        p.write_text(new_text)
        with pytest.raises(ScenarioError) as err:
            check_scenario(p)
        return str(err.value)

    # setting the bound parameter too (the old duplication) is refused
    twice = text.replace('"gamma0[2]" = 180.0', '"gamma0[2]" = 180.0\n"p_true[2]" = 2.0')
    assert "controller.p_true[2] takes its value from plant.m_b" in check(twice)
    # as is an --set on it
    p = tmp_path / "ok.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError, match=r"p_true\[2\] takes its value from plant\.m_b"):
        check_scenario(p, set={"controller.p_true[2]": 2.5})
    # and an event on it
    ev = text + '\n[[events]]\ntime = 0.5\nset = { "controller.p_true[2]" = 3.0 }\n'
    assert "controller.p_true[2] takes its value from plant.m_b" in check(ev)
    # a target that could not follow an event of its source
    fixed = (text + '\n[[connections]]\nfrom = "plant.m_a"\nto = "controller.p_hat0[1]"\n'
             '\n[[events]]\ntime = 0.5\nset = { "plant.m_a" = 4.5 }\n').replace('"p_hat0[1]" = 3.0\n', "")
    assert "controller.p_hat0[1], which takes its value" in check(fixed) and "is not tunable" in check(fixed)
    # a parameter into an input is not a parameter connection
    into_input = text.replace('to = "controller.p_true[1]"', 'to = "controller.phi_d[1]"')
    assert "a connection from a parameter (plant.m_a) goes to a parameter" in check(into_input)
