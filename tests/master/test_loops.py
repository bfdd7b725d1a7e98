"""Algebraic loops solved at every communication point (master/loops.py), on the C test FMU CFunc
(``y = a*u + b + c*cos(u)``, direct feedthrough y <- u), against closed forms.

Tolerances: the solver stops at ``|G(x) - x| <= loop_tolerance * max(1, |x|)`` (default 1e-12); the
loops here contract or are solved by Newton, so the error to the exact root is within a few times
that: every answer is asserted to 1e-10 absolute (the issue's figure), most to 1e-12.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from armcosim import run_scenario
from armcosim.cli import main
from armcosim.errors import StepError
from testfmus.scenarios import events, scenario

pytestmark = [pytest.mark.fmu, pytest.mark.integration]

#: x = cos(x): the Dottie number (the fixed point of the cosine), to 16 digits
DOTTIE = 0.7390851332151607


def two_blocks(f1: str, f2: str, *, algorithm: str = "jacobi", extra: str = "", tail: str = "",
               stop=1.0, step=0.1, integrate: bool = True) -> str:
    """f1.y -> f2.u, f2.y -> f1.u (a loop through both), and f1.y integrated by int (no feedthrough)."""
    comps = {"f1": ("CFunc.fmu", f1), "f2": ("CFunc.fmu", f2)}
    conns = [("f1.y", "f2.u"), ("f2.y", "f1.u")]
    if integrate:
        comps["int"] = ("CIntegrator.fmu", "x0 = 0.0")
        conns.append(("f1.y", "int.u"))
    text = scenario(stop=stop, step=step, algorithm=algorithm, components=comps, connections=conns, tail=tail)
    return text.replace(f"step = {step}\n", f"step = {step}\n{extra}", 1)


def linear_root(a1, b1, a2, b2):
    """y1 = a1 y2 + b1, y2 = a2 y1 + b2, solved by hand: y1 = (a1 b2 + b1) / (1 - a1 a2)."""
    y1 = (a1 * b2 + b1) / (1 - a1 * a2)
    return y1, a2 * y1 + b2


def test_linear_loop_solved_where_plain_fixed_point_diverges(fmu_dir, write_scenario, tmp_path):
    """Loop gain a1*a2 = -1.5: x <- G(x) diverges; the relaxed iteration solves it to the closed form at
    every point, the integrator downstream steps with it (int.y = y1 t), and an event re-solves it."""
    a1, b1, a2, b2 = 0.5, 1.0, -3.0, 2.0
    path = write_scenario(two_blocks(f"a = {a1}, b = {b1}", f"a = {a2}, b = {b2}",
                                     tail='[output]\nvariables = ["f1.y", "f2.y", "f1.u", "int.y"]\n'
                                          + events((0.5, '"f1.b" = 3.0'))))
    r = run_scenario(path, out=tmp_path / "out")
    y1, y2 = linear_root(a1, b1, a2, b2)
    y1e, y2e = linear_root(a1, 3.0, a2, b2)
    assert (y1, y2, y1e) == pytest.approx((0.8, -0.4, 1.6), abs=1e-15)     # the hand solution
    t = r["time"]
    before = t < 0.5 - 1e-9
    np.testing.assert_allclose(r["f1.y"][before], y1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["f2.y"][before], y2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["f1.y"][~before], y1e, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["f2.y"][~before], a2 * y1e + b2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["f1.u"], r["f2.y"], rtol=0, atol=1e-12)   # an input is its source's value
    # int.y(t) = integral of y1: 0.8 t up to 0.5, then 1.6 per second
    np.testing.assert_allclose(r["int.y"], np.where(before, y1 * t, y1 * 0.5 + y1e * (t - 0.5)), atol=1e-11)
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    loops = run["algebraic_loops"]
    assert loops["loops"] == [["f1.y", "f2.y"]]
    assert loops["points"] == 11 and loops["residual_max"] <= 1e-12
    assert run["stepping_loop"] == "python" and "algebraic loop" in run["stepping_loop_reason"]


def test_cosine_loop_reaches_the_dottie_number(fmu_dir, write_scenario):
    """x = cos(x) (f1: y = cos u, f2: y = u): a contraction (|sin x| = 0.67), solved to 1e-12."""
    r = run_scenario(write_scenario(two_blocks("a = 0.0, c = 1.0", "a = 1.0")))
    np.testing.assert_allclose(r["f1.y"], DOTTIE, rtol=0, atol=1e-12)
    assert r.metadata["algebraic_loops"]["residual_max"] <= 1e-12


def test_nonlinear_loop_where_plain_fixed_point_diverges(fmu_dir, write_scenario):
    """x = -2x + cos(x): one root (3x - cos x is increasing), |G'(x*)| = 2 + sin(x*) = 2.31 > 1, so
    x <- G(x) runs away; the solver reaches the root brentq brackets on [0, 1] (an independent solver)."""
    root = brentq(lambda x: 3 * x - math.cos(x), 0.0, 1.0, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    assert 2 + math.sin(root) > 2.3
    r = run_scenario(write_scenario(two_blocks("a = -2.0, c = 1.0", "a = 1.0",
                                               extra="loop_max_iterations = 40\n")))
    np.testing.assert_allclose(r["f1.y"], root, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["f2.y"], root, rtol=0, atol=1e-12)


def test_loop_without_solution_is_refused_with_its_variables_named(fmu_dir, write_scenario, capsys, tmp_path):
    """x = x + 1 has no solution: a StepError naming f1.y and f2.y, exit 1 from `armcosim run`, no traceback."""
    path = write_scenario(two_blocks("a = 1.0, b = 1.0", "a = 1.0", integrate=False))
    with pytest.raises(StepError) as err:
        run_scenario(path)
    text = str(err.value)
    assert "algebraic loop over f1.y, f2.y not solved at t = 0 s" in text
    assert "loop_tolerance = 1e-12" in text and "loop_max_iterations = 100" in text
    code = main(["run", str(path), "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert code != 0
    assert "algebraic loop over f1.y, f2.y not solved" in captured.err
    assert "Traceback" not in captured.err


def test_iteration_limit_is_the_scenarios(fmu_dir, write_scenario):
    """The linear loop of gain -1.5: its first iteration is the plain (diverging) one, so
    loop_max_iterations = 1 is refused (at t = 0, in the initial exchange); 30 is enough."""
    blocks = ("a = 0.5, b = 1.0", "a = -3.0, b = 2.0")
    with pytest.raises(StepError, match=r"not solved at t = 0 s: after 1 iterations"):
        run_scenario(write_scenario(two_blocks(*blocks, extra="loop_max_iterations = 1\n")))
    r = run_scenario(write_scenario(two_blocks(*blocks, extra="loop_max_iterations = 30\nloop_tolerance = 1e-11\n"),
                                    name="two.toml"))
    np.testing.assert_allclose(r["f1.y"], 0.8, rtol=0, atol=1e-11)
    assert r.metadata["algebraic_loops"]["tolerance"] == 1e-11
    assert r.metadata["algebraic_loops"]["max_iterations"] == 30
    assert 2 <= r.metadata["algebraic_loops"]["initialization"]["iterations"] <= 2 * 30   # two exchanges


@pytest.mark.parametrize("key, value, expected", [
    ("loop_tolerance", "0.0", "expected a float in (0, 0.1)"),
    ("loop_tolerance", '"tight"', "expected a float in (0, 0.1)"),
    ("loop_max_iterations", "0", "expected an integer >= 1, got 0"),
    ("loop_max_iterations", "2.5", "expected an integer >= 1, got 2.5"),
])
def test_loop_keys_checked(fmu_dir, write_scenario, capsys, key, value, expected):
    path = write_scenario(two_blocks("a = 0.0, c = 1.0", "a = 1.0", extra=f"{key} = {value}\n"))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"[experiment].{key}: {expected}" in err and "Traceback" not in err


def test_gauss_seidel_initial_exchange_solves_the_loop(fmu_dir, write_scenario, caplog):
    """Under Gauss-Seidel the sweep breaks the loop while stepping, but the initial exchange (which used
    to end with 'did not reach a fixed point' after 50 passes of a diverging iteration) is solved: the
    row at t = 0 is the closed form."""
    a1, b1, a2, b2 = 0.5, 1.0, -3.0, 2.0
    r = run_scenario(write_scenario(two_blocks(f"a = {a1}, b = {b1}", f"a = {a2}, b = {b2}",
                                               algorithm="gauss-seidel")))
    y1, y2 = linear_root(a1, b1, a2, b2)
    assert abs(r["f1.y"][0] - y1) <= 1e-12 and abs(r["f2.y"][0] - y2) <= 1e-12
    assert "did not reach a fixed point" not in caplog.text
    assert r.metadata["initialization"]["converged"] is True
    assert r.metadata["algebraic_loops"]["initialization"]["residual_max"] <= 1e-12


def test_loop_of_gains_with_undeclared_dependencies_is_solved(fmu_dir, write_scenario):
    """The wiring the validation used to refuse (g.y -> g2.u -> g2.y -> g.u, g2 declaring no
    dependencies) runs: with CSource adding nothing the loop y = 2*0.25*y + ... has the root 0."""
    path = write_scenario(scenario(stop=0.3, step=0.1,
                                   components={"g": ("CGain.fmu", "k = 2.0, bypass = false"),
                                               "g2": ("CGainUndeclared.fmu", "k = 0.25, bypass = false")},
                                   connections=[("g.y", "g2.u"), ("g2.y", "g.u")]))
    r = run_scenario(path)
    np.testing.assert_array_equal(r["g.y"], 0.0)
    assert r.metadata["algebraic_loops"]["loops"] == [["g.y", "g2.y"]]
