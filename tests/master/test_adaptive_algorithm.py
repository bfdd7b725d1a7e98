"""algorithm = "adaptive", extrapolation = "none" (master/adaptive.py): step doubling with rollback, on C FMUs with FMU state
(CIntegratorS, CGainS, CSourceS: canGetAndSetFMUstate), against closed forms.

Oracles: x' = -3x under Jacobi is explicit Euler, so a step h multiplies x by (1 - 3h) exactly; the
exact solution is exp(-3t). The ramp x' = t with the input held over a step gains t0*h per step
(exact: t0*h + h²/2), so the error of every step is known in closed form.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from armcosim import run_scenario
from armcosim.cli import main
from armcosim.master import check_scenario
from armcosim.errors import ScenarioError
from testfmus.scenarios import events, scenario

pytestmark = [pytest.mark.fmu, pytest.mark.integration]


def decay(*, extra: str, tail: str = "", integrator: str = "CIntegratorS.fmu", stop=2.0, step="1e-4") -> str:
    text = scenario(stop=stop, step=step, algorithm="adaptive",
                    components={"int": (integrator, "x0 = 1.0"), "gain": ("CGainS.fmu", "k = -3.0, bypass = false")},
                    connections=[("int.y", "gain.u"), ("gain.y", "int.u")],
                    tail="[output]\noutput_interval = 0.1\n" + tail)
    return text.replace(f"step = {step}\n", f"step = {step}\nextrapolation = \"none\"\n{extra}", 1)


def test_decay_error_controlled_on_a_fixed_output_grid(fmu_dir, write_scenario):
    """rtol = atol = 1e-5: the rows are the 0.1 s grid, each row is the product of the kept half steps'
    Euler factors (so the steps the run reports are the steps it took), the step grows as x decays, and a
    100 times tighter tolerance gives a final error at least 5 times smaller (local error ~ h², global ~ h:
    the error goes as sqrt(tol), 10x; measured 9.1x)."""
    def run(tol, name):
        r = run_scenario(write_scenario(decay(extra=f"rtol = {tol}\natol = {tol}\nstep_max = 0.1\n"), name=name))
        return r, abs(r.final("int.y") - math.exp(-6.0))

    r, err = run(1e-5, "a.toml")
    np.testing.assert_allclose(r["time"], np.arange(21) * 0.1, rtol=0, atol=1e-12)
    a = r.metadata["adaptive"]
    steps = np.array(a["steps"]["rows"])
    assert a["accepted"] == len(steps) and a["do_step_calls"] == 2 * 3 * (a["accepted"] + a["rejected"])
    assert steps[-1, 0] == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_allclose(np.cumsum(steps[:, 1]), steps[:, 0], rtol=0, atol=1e-12)
    assert steps[:, 1].min() >= 1e-4 * (1 - 1e-9) and steps[:, 1].max() <= 0.1 + 1e-12
    assert steps[:, 1].max() > 20 * steps[0, 1]                 # the step grew as x decayed
    x = np.cumprod((1 - 1.5 * steps[:, 1]) ** 2)                # the kept halves: two Euler steps of h/2
    on_rows = np.isin(np.round(steps[:, 0], 9), np.round(r["time"], 9))
    np.testing.assert_allclose(r["int.y"][1:], x[on_rows], rtol=1e-12)
    assert max(s[2] for s in steps) <= 1.0
    _, err_tight = run(1e-7, "b.toml")
    assert err_tight < err / 5, (err, err_tight)
    # the summed local estimates ignore that the decay damps early errors: conservative (measured 27x)
    est = a["error_estimate"]["int.y"]
    true = math.exp(-6.0) - r.final("int.y")
    assert est / true >= 1.0, (est, true)


def test_ramp_error_estimate_is_exact(fmu_dir, write_scenario):
    """x' = t held over each step: the halves' error is h²/4 per step, which is the difference of the
    whole step and the halves: the summed estimate is the true error T²/2 - x(T), to rounding."""
    text = scenario(stop=1.0, step=0.01, algorithm="adaptive",
                    components={"src": "CSourceS.fmu", "int": "CIntegratorS.fmu"}, connections=[("src.y", "int.u")],
                    tail="[output]\noutput_interval = 0.25\n")
    r = run_scenario(write_scenario(text.replace("step = 0.01\n", "step = 0.01\nstep_max = 0.25\nextrapolation = \"none\"\n")))
    a = r.metadata["adaptive"]
    assert a["rejected"] == 0 and a["h_max"] == pytest.approx(0.25)   # src.y is exact: no error to control
    h = np.array(a["steps"]["rows"])[:, 1]
    assert r.final("int.y") == pytest.approx(0.5 - np.sum(h ** 2) / 4, rel=1e-13)
    assert a["error_estimate"]["int.y"] == pytest.approx(0.5 - r.final("int.y"), rel=1e-12)


def test_events_and_stop_are_landed_on(fmu_dir, write_scenario, tmp_path):
    """An event at 0.5503 s (a grid point, not an output row) is a step boundary; k changes there."""
    r = run_scenario(write_scenario(decay(extra="rtol = 1e-4\natol = 1e-4\n", tail=events((0.5503, '"gain.k" = -1.0')))))
    ends = np.array(r.metadata["adaptive"]["steps"]["rows"])[:, 0]
    assert np.any(np.abs(ends - 0.5503) < 1e-12)
    assert r.metadata["events_applied"][0]["time"] == pytest.approx(0.5503, abs=1e-12)


def test_unavailable_without_fmu_state_names_the_component(fmu_dir, write_scenario, capsys):
    path = write_scenario(decay(extra="", integrator="CIntegrator.fmu"))
    with pytest.raises(ScenarioError, match=r"\[components.int\]: algorithm = \"adaptive\" is unavailable: "
                                            r"CIntegrator.fmu does not offer canGetAndSetFMUstate"):
        check_scenario(path)
    assert main(["validate", str(path)]) == 2
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("extra, expected", [
    ("step_min = 0.00015\n", "[experiment].step_min: expected a whole multiple of step"),
    ("rtol = 0.0\n", "[experiment].rtol: expected a float in (0, 1), got 0.0"),
    ("step_min = 0.2\nstep_max = 0.1\n", "[experiment].step_min: expected step_min <= step_max"),
])
def test_adaptive_keys_checked(fmu_dir, write_scenario, capsys, extra, expected):
    assert main(["validate", str(write_scenario(decay(extra=extra)))]) == 2
    assert expected in capsys.readouterr().err


def test_adaptive_keys_refused_under_another_algorithm(fmu_dir, write_scenario, capsys):
    path = write_scenario(decay(extra="rtol = 1e-3\n").replace('algorithm = "adaptive"', 'algorithm = "jacobi"'))
    assert main(["validate", str(path)]) == 2
    assert '[experiment].rtol: used only by algorithm = "adaptive"' in capsys.readouterr().err


def test_plot_draws_the_step_sizes(fmu_dir, write_scenario, tmp_path, capsys):
    """`armcosim plot RUN` of an adaptive run writes step_size.png beside the component figures; a fixed-step
    run gets none."""
    pytest.importorskip("matplotlib")
    from PIL import Image

    path = write_scenario(decay(extra="rtol = 1e-4\natol = 1e-4\n"))
    assert main(["run", str(path), "--out", str(tmp_path / "a")]) == 0
    assert main(["plot", str(tmp_path / "a")]) == 0
    png = tmp_path / "a" / "plots" / "step_size.png"
    assert str(png) in capsys.readouterr().out
    with Image.open(png) as im:
        assert im.size[0] > 300 and len(set(im.convert("L").getdata())) > 10     # a drawn figure, not blank
    fixed = write_scenario(decay(extra="").replace('algorithm = "adaptive"', 'algorithm = "jacobi"')
                           .replace('extrapolation = "none"\n', "")
                           .replace('"CIntegratorS.fmu"', '"CIntegrator.fmu"'), name="fixed.toml")
    assert main(["run", str(fixed), "--out", str(tmp_path / "b")]) == 0
    assert main(["plot", str(tmp_path / "b")]) == 0
    assert not (tmp_path / "b" / "plots" / "step_size.png").exists()


def test_unavailable_with_a_step_multiple(fmu_dir, write_scenario):
    path = write_scenario(decay(extra="").replace('fmu = "CGainS.fmu"', 'fmu = "CGainS.fmu"\nstep_multiple = 2'))
    with pytest.raises(ScenarioError, match=r"\[components.gain\]: algorithm = \"adaptive\" is unavailable: "
                                            r"step_multiple = 2"):
        check_scenario(path)
