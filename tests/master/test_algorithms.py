"""Jacobi and Gauss-Seidel against closed-form answers, on C FMUs (not made by pythonfmu).

Tolerances: the C models are exact difference equations (explicit Euler of a
held input), so master results must equal the closed forms up to floating-point
rounding of a few hundred additions: relative 1e-12.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from armcosim import run_scenario
from armcosim.master import check_scenario
from armcosim.master.algorithms import ops_summary
from testfmus.scenarios import scenario, source_into

pytestmark = [pytest.mark.fmu, pytest.mark.integration]
RTOL = 1e-12  # rounding only: the models are exact recurrences



def ramp(algo: str) -> str:
    """CSource (y = t) into CIntegrator, 1 s in steps of 0.01 s."""
    return source_into(step=0.01, algorithm=algo)


def test_the_scenario_names_are_exactly_the_implemented_algorithms():
    """scenario.model.ALGORITHMS is the one list of names; each gives its own algorithm, nothing else does."""
    from armcosim.master.algorithms import get_algorithm
    from armcosim.scenario.model import ALGORITHMS

    assert ALGORITHMS == ("jacobi", "gauss-seidel", "jacobi-sampled", "adaptive")
    assert [get_algorithm(n).name for n in ALGORITHMS] == list(ALGORITHMS)
    with pytest.raises(ValueError, match="unknown algorithm 'seidel'; expected one of jacobi, gauss-seidel"):
        get_algorithm("seidel")


@pytest.mark.parametrize("algo, expected", [
    ("jacobi", lambda h, N: h * h * N * (N - 1) / 2),        # u = t_k over [t_k, t_k+1]
    ("gauss-seidel", lambda h, N: h * h * N * (N + 1) / 2),  # source stepped first: u = t_k+1
])
def test_ramp_into_integrator(fmu_dir, write_scenario, algo, expected):
    r = run_scenario(write_scenario(ramp(algo)))
    h, N = 0.01, 100
    k = np.arange(N + 1)
    assert r.columns == ["time", "src.y", "src.steps", "src.odd", "int.y"]
    np.testing.assert_allclose(r["time"], k * h, rtol=0, atol=0)  # t_k = start + k*h exactly
    np.testing.assert_allclose(r["int.y"], [expected(h, n) for n in k], rtol=RTOL, atol=1e-15)
    # both bracket the exact integral T^2/2 by h*T/2
    assert abs(r.final("int.y") - 0.5) == pytest.approx(h / 2, rel=1e-9)


def feedback(h: float, algo: str) -> str:
    """CIntegrator (x0 = 1) through CGain (k = -3) back into itself: x' = -3 x."""
    return scenario(stop=2.0, step=h, algorithm=algo,
                    components={"int": ("CIntegrator.fmu", "x0 = 1.0"), "gain": ("CGain.fmu", "k = -3.0")},
                    connections=[("int.y", "gain.u"), ("gain.y", "int.u")])


@pytest.mark.parametrize("algo", ["jacobi", "gauss-seidel"])
def test_feedback_loop_closed_form_and_order(fmu_dir, write_scenario, algo):
    """x' = -a x through integrator + feedthrough gain: x_N = (1 - a h)^N; error vs exp(-aT) is O(h)."""
    a, T = 3.0, 2.0
    errs = []
    for h in (0.02, 0.01, 0.005):
        r = run_scenario(write_scenario(feedback(h, algo)))
        N = round(T / h)
        x = r["int.y"]
        np.testing.assert_allclose(x, (1 - a * h) ** np.arange(N + 1), rtol=1e-11)
        # the feedthrough gain is consistent at every recorded point (propagated at t_k)
        np.testing.assert_array_equal(r["gain.y"], -a * x)
        errs.append(abs(x[-1] - math.exp(-a * T)))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(1.8 < q < 2.2 for q in ratios), ratios  # first order: halving h halves the error


# a feedthrough chain src -> g1 -> g2 -> int, connections listed out of order
CHAIN = scenario(stop=0.5, step=0.1,
                 components={"src": ("CSource.fmu", "offset = 1.0, slope = 2.0"), "g1": ("CGain.fmu", "k = 3.0"),
                             "g2": ("CGain.fmu", "k = -0.5"), "int": "CIntegrator.fmu"},
                 connections=[("g1.y", "g2.u"), ("src.y", "g1.u"), ("g2.y", "int.u")])


def test_jacobi_propagates_feedthrough_chain_in_topological_order(fmu_dir, write_scenario):
    path = write_scenario(CHAIN)
    system = check_scenario(path)
    from armcosim.master.algorithms import Jacobi
    plan = Jacobi().plan(system)
    assert ops_summary(plan.propagate) == "get src(3), get int(1), set g1(1), get g1(1), set g2(1), get g2(1), set int(1)"
    r = run_scenario(path)
    y = 1.0 + 2.0 * r["time"]
    np.testing.assert_allclose(r["g2.y"], -1.5 * y, rtol=RTOL)  # same-time values along the chain, t_0 included
    h = 0.1
    expected = np.concatenate([[0.0], np.cumsum(h * -1.5 * y[:-1])])
    np.testing.assert_allclose(r["int.y"], expected, rtol=RTOL, atol=1e-15)


def test_the_system_owns_its_algorithm_and_plan_and_an_execution_takes_another(fmu_dir, write_scenario):
    """The plan is the system's (made once); Execution(plan=...) runs another one: the sampled
    Jacobi plan delays g2.y by one step along the feedthrough chain (oracle: the Jacobi run)."""
    from armcosim.master import Execution
    from armcosim.master.algorithms import Jacobi, SampledJacobi
    path = write_scenario(CHAIN)
    system = check_scenario(path)
    assert system.algorithm == Jacobi() and system.algorithm.name == "jacobi"
    assert system.plan is system.plan and system.plan == Jacobi().plan(system)
    assert system.component_order == ("src", "g1", "g2", "int")
    with Execution(system, progress=False) as ex:
        same = ex.run()
    other = SampledJacobi().plan(system)
    with Execution(system, plan=other, progress=False) as ex:
        assert ex.plan is other
        lagged = ex.run()
    assert lagged.metadata["plan"]["propagate"][0] == "get src"
    assert not np.array_equal(lagged["g2.y"], same["g2.y"])
    np.testing.assert_array_equal(lagged["g2.y"][2:], same["g2.y"][:-2])   # g1 then g2: two steps late


def test_multirate_holds_outputs(fmu_dir, write_scenario):
    path = write_scenario(ramp("jacobi").replace('fmu = "CIntegrator.fmu"',
                                                             'fmu = "CIntegrator.fmu"\nstep_multiple = 4'))
    r = run_scenario(path)
    h, m = 0.01, 4
    k = np.arange(101)
    j = k // m  # the integrator's last communication point is m*j
    expected = (m * h) * (m * h) * j * (j - 1) / 2  # sum_i (m h) * (m i h), i < j
    np.testing.assert_allclose(r["int.y"], expected, rtol=RTOL, atol=1e-15)
    assert r.metadata["components"]["int"]["step_multiple"] == 4


def test_event_changes_tunable_parameter_at_its_point(fmu_dir, write_scenario):
    path = write_scenario(CHAIN + """
[[events]]
time = 0.3
set = { "g1.k" = 10.0 }
""")
    r = run_scenario(path)
    y = 1.0 + 2.0 * r["time"]
    k1 = np.where(r["time"] >= 0.3 - 1e-12, 10.0, 3.0)
    np.testing.assert_allclose(r["g2.y"], -0.5 * k1 * y, rtol=RTOL)
    assert r.metadata["events_applied"] == [
        {"time": pytest.approx(0.3), "index": 3, "origin": "[[events]] #1", "set": {"g1.k": 10.0}}]


def test_output_interval_and_selected_variables(fmu_dir, write_scenario):
    path = write_scenario(CHAIN + """
[output]
variables = ["g2.y", "g1.k", "int.u"]
output_interval = 0.2
""".replace("stop = 0.5", "stop = 0.4"))
    text = path.read_text().replace("stop = 0.5", "stop = 0.4")
    path.write_text(text)
    r = run_scenario(path)
    assert r.columns == ["time", "g2.y", "g1.k", "int.u"]
    np.testing.assert_allclose(r["time"], [0.0, 0.2, 0.4], rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["g1.k"], 3.0)           # a parameter, read at record time
    np.testing.assert_allclose(r["int.u"], r["g2.y"])    # an input equals its source


def test_integer_and_boolean_exchange_and_parameters(fmu_dir, write_scenario):
    path = write_scenario(scenario(
        stop=0.4, step=0.1,
        components={"src": ("CSource.fmu", "mode = 3, enabled = true, slope = 0.0, offset = 1.0"),
                    "g": ("CGain.fmu", "k = 5.0")},
        connections=[("src.odd", "g.bypass"), ("src.y", "g.u")]))
    r = run_scenario(path)
    np.testing.assert_array_equal(r["src.steps"], [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(r["src.odd"], [0, 1, 0, 1, 0])
    np.testing.assert_array_equal(r["src.y"], 4.0)  # offset + mode (Integer parameter)
    np.testing.assert_array_equal(r["g.y"], [20.0, 4.0, 20.0, 4.0, 20.0])  # bypass (Boolean input) toggles
    r2 = run_scenario(path, set={"src.enabled": False})
    np.testing.assert_array_equal(r2["src.y"], 1.0)


def test_same_scenario_gives_bit_identical_results(fmu_dir, write_scenario, tmp_path):
    path = write_scenario(feedback(0.01, "jacobi"))
    a = run_scenario(path, out=tmp_path / "a")
    b = run_scenario(path, out=tmp_path / "b")
    assert a.data.tobytes() == b.data.tobytes()
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()


def test_gauss_seidel_order_and_algebraic_loop_allowed(fmu_dir, write_scenario):
    """A feedthrough ring is a loop under Jacobi but runs under Gauss-Seidel in the given order."""
    path = write_scenario(scenario(
        stop=0.3, step=0.1, algorithm="gauss-seidel", order=["g2", "g1"],
        components={"g1": ("CGain.fmu", "k = 0.5"), "g2": ("CGain.fmu", "k = 2.0")},
        connections=[("g1.y", "g2.u"), ("g2.y", "g1.u")]))
    r = run_scenario(path)
    assert r.metadata["experiment"]["order"] == ["g2", "g1"]
    np.testing.assert_array_equal(r["g1.y"], 0.0)  # the ring's fixed point from zero start values


def test_output_interval_not_dividing_still_records_stop(fmu_dir, write_scenario):
    path = write_scenario(ramp("jacobi") + "[output]\noutput_interval = 0.3\n")
    r = run_scenario(path)
    np.testing.assert_allclose(r["time"], [0.0, 0.3, 0.6, 0.9, 1.0], atol=1e-12)


def test_sampled_jacobi_delays_feedthrough_by_one_step(fmu_dir, write_scenario):
    """Ecos/libcosim-style Jacobi: gain.y read at t_k still holds −a·x_{k−1} (its input of the
    previous step), so x_{k+1} = x_k − a h x_{k−1} after a consistent start (u_0 = −a x_0)."""
    a, h = 3.0, 0.01
    r = run_scenario(write_scenario(feedback(h, "jacobi-sampled")))
    N = round(2.0 / h)
    x = [1.0, 1.0 - a * h]
    for k in range(1, N):
        x.append(x[k] - a * h * x[k - 1])
    np.testing.assert_allclose(r["int.y"], x, rtol=1e-11)
    # and it is not the resolved Jacobi answer
    assert abs(r.final("int.y") - (1 - a * h) ** N) > 1e-6


@pytest.mark.parametrize("order, expected", [
    (["src", "int"], lambda h, N: h * h * N * (N + 1) / 2),   # source first: the integrator sees t_k+1
    (["int", "src"], lambda h, N: h * h * N * (N - 1) / 2),   # integrator first: it sees t_k
])
def test_gauss_seidel_follows_the_given_order_as_predicted(fmu_dir, write_scenario, order, expected):
    """A two-block system with a known answer for each order: CSource (y = t) into CIntegrator
    under Gauss-Seidel. Stepped in the given order, the integrator's input is the source's
    latest output: y(t_k+1) when the source goes first, y(t_k) when the integrator does, so the
    right or the left Riemann sum of t (closed forms; the default order is the first)."""
    path = write_scenario(scenario(stop=1.0, step=0.01, algorithm="gauss-seidel", order=order,
                                   components={"src": "CSource.fmu", "int": "CIntegrator.fmu"},
                                   connections=[("src.y", "int.u")]))
    r = run_scenario(path)
    h, N = 0.01, 100
    assert r.metadata["experiment"]["order"] == order
    np.testing.assert_allclose(r["int.y"], [expected(h, n) for n in range(N + 1)], rtol=RTOL, atol=1e-15)


@pytest.mark.parametrize("names", [("a", "b", "c"), ("c", "a", "b"), ("b", "c", "a"), ("c", "b", "a")])
@pytest.mark.parametrize("algo", ["jacobi", "gauss-seidel"])
def test_ties_in_the_component_order_follow_the_file(fmu_dir, write_scenario, names, algo):
    """Independent components (no connection between them) are a tie of the topological
    order: they keep the order of the scenario file, whatever their names, and so does each
    one's source placed before it; the plan and run.json follow it."""
    comps = {}
    conns = []
    for n in names:                       # each: its own source feeding an integrator
        comps[f"s{n}"] = "CSource.fmu"
        comps[n] = "CIntegrator.fmu"
        conns.append((f"s{n}.y", f"{n}.u"))
    system = check_scenario(write_scenario(scenario(stop=0.1, step=0.1, algorithm=algo, components=comps,
                                                    connections=conns)))
    expected = tuple(x for n in names for x in (f"s{n}", n))
    assert system.component_order == expected
    steps = [op for op in ops_summary(system.plan.advance).split(", ") if op.startswith("step")]
    assert steps == [f"step {c}" for c in expected]
