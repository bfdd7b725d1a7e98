"""The Python API (docs/api.md): the example script, scenario changes through the same
validation, results (vector access, units, repr, pandas), compare, overlay figures."""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import armcosim
from armcosim import api
from armcosim.errors import ScenarioError
from armcosim.papers.fotouhi1999 import reference

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "fotouhi_case1.toml"

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def tour(fmu_dir, tmp_path_factory):
    """examples/api_tour.py run as a user runs it, into a folder kept for the checks below."""
    out = tmp_path_factory.mktemp("tour")
    done = subprocess.run([sys.executable, "-W", "error", str(ROOT / "examples" / "api_tour.py"), str(out)],
                          capture_output=True, text=True, timeout=300, env={**os.environ})
    assert done.returncode == 0, done.stdout + done.stderr
    return out, done.stdout


def test_example_script_runs_and_reruns_bit_identically(tour):
    out, text = tour
    assert "rerun bit-identical: True" in text
    assert "rejected:" in text and "plant.m_b" in text and "min from modelDescription" in text
    assert (out / "plots" / "controller.p_hat[2].png").stat().st_size > 10_000
    a = armcosim.load_result(out / "heavy")
    b = armcosim.load_result(out / "rerun")
    assert np.array_equal(a.data, b.data)


def test_changed_parameter_reaches_the_plant(tour):
    # oracle: the monolithic scipy reference with the plant's m_b = 2.5 kg (case 1 otherwise);
    # the co-simulation lags it by about a step, so after the transient (t >= 0.5 s) the
    # estimate agrees within 0.3 % of m_b (measured 1.1e-3 relative at t = 1 s)
    out, _ = tour
    heavy = armcosim.load_result(out / "heavy")
    base = armcosim.load_result(out / "base")
    setup = reference.load_setup(CASE1, stop=1.0)
    setup.plant["m_b"] = 2.5
    ref = reference.columns(reference.simulate(setup), setup)
    late = heavy.time >= 0.5
    err = np.max(np.abs(heavy["controller.p_hat[2]"][late] - ref["controller.p_hat[2]"][late]))
    assert err < 3e-3 * 2.5, err
    # and the unchanged run is a different run: its estimate heads for 2 kg, not 2.5 kg
    assert abs(base.final("controller.p_hat[2]") - ref["controller.p_hat[2]"][-1]) > 0.1
    assert heavy.overrides == {"stop": 1.0, "set": {"plant.m_b": 2.5}}


def test_vector_access_units_and_repr(tour):
    from fmpy import read_model_description
    out, _ = tour
    r = armcosim.load_result(out / "heavy")
    p = r["controller.p_hat"]
    assert p.shape == (len(r.data), 10)
    assert np.array_equal(p[:, 1], r["controller.p_hat[2]"]) and np.array_equal(p, r.vector("controller.p_hat"))
    assert "controller.p_hat" in r and "controller.p_ht" not in r
    with pytest.raises(KeyError, match="did you mean 'controller.p_hat'"):
        r["controller.p_ht"]
    with pytest.raises(KeyError, match="did you mean 'controller.tau'"):   # recorded on the other side
        r.unit("plant.tau")                                               # of the connection (was: plant.tip_z)
    # units as the FMUs' modelDescriptions declare them (read here with fmpy, not our reader)
    fmu = Path(r.metadata["components"]["plant"]["fmu"])
    md = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    unit_of = {v.name: (v.unit or (v.declaredType.unit if v.declaredType is not None else None)) for v in md.values()}
    assert r.unit("plant.phi") == unit_of["phi[1]"] == "rad"
    assert r.units["plant.dphi[2]"] == unit_of["dphi[2]"] and r.units["time"] == "s"
    assert r.unit("controller.p_hat[7]") == "N.m.s/rad"
    text = repr(r)
    assert len(text) < 200 and "1001 rows" in text and "plant.m_b=2.5" in text, text
    assert r.expand(["plant.phi", "time"]) == ["plant.phi[1]", "plant.phi[2]", "time"]


@pytest.mark.extra("pandas", "pandas")
def test_to_pandas(tour):
    out, _ = tour
    r = armcosim.load_result(out / "heavy")
    df = r.to_pandas(["plant.phi", "controller.e_x"])
    assert list(df.columns) == ["plant.phi[1]", "plant.phi[2]", "controller.e_x"]
    assert np.array_equal(df.index.to_numpy(), r.time) and np.array_equal(df["plant.phi[2]"].to_numpy(),
                                                                           r["plant.phi[2]"])
    assert df.attrs["units"]["plant.phi[1]"] == "rad"


def test_to_pandas_without_pandas_says_how_to_get_it(tour, monkeypatch):
    out, _ = tour
    r = armcosim.load_result(out / "heavy")
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError) as e:
        r.to_pandas()
    assert str(e.value) == "SimulationResult.to_pandas needs pandas: pip install 'armcosim[pandas]'"


def test_scenario_changes_go_through_the_same_checks(fmu_dir):
    sc = api.load_scenario(CASE1)
    with pytest.raises(ScenarioError, match=r"override plant\.m_b: expected a float >= 0"):
        api.with_parameters(sc, {"plant.m_b": -1.0})
    with pytest.raises(ScenarioError, match="no component named 'plnt'"):
        api.with_parameters(sc, {"plnt.m_b": 1.0})
    with pytest.raises(ScenarioError, match="does not divide"):
        api.with_experiment(sc, stop=1.0, step=0.3)
    with pytest.raises(ScenarioError, match="has no variable 'taux' \\(did you mean 'tau'\\?\\)"):
        api.with_connections(sc, add=["controller.taux -> plant.tau"])
    with pytest.raises(ScenarioError, match="it has: plant.phi -> controller.phi;"):
        api.with_connections(sc, remove=["controller.tau -> plant.phi"])
    # a vector set whole replaces earlier element values; later changes win
    s2 = api.with_parameters(api.with_parameters(sc, {"controller.kp[1]": 100.0}), {"controller.kp": [200, 201]})
    kp = {p.variable: p.value for p in s2.component("controller").parameters if p.variable.startswith("kp")}
    assert kp == {"kp[1]": 200, "kp[2]": 201}
    s3 = api.with_parameters(s2, {"plant.m_b": 2.5})
    assert dict(s3.overrides)["set"] == {"controller.kp": [200, 201], "plant.m_b": 2.5}
    # the original is untouched (frozen data); no keyword other than check is taken
    assert dict(sc.overrides) == {}
    for fn in (api.with_parameters, api.with_experiment, api.with_connections, api.overlay):
        import inspect
        assert not any(p.kind is p.VAR_KEYWORD for p in inspect.signature(fn).parameters.values()), fn


def test_connection_change_is_run_and_recorded(fmu_dir, tmp_path):
    # drop the resolved acceleration and feed the lagged one instead: a different run
    sc = api.with_experiment(api.load_scenario(CASE1), stop=0.2)
    lag = api.with_connections(sc, remove=["plant.ddphi -> controller.ddphi"],
                               add=[("plant.ddphi_lag", "controller.ddphi")])
    a = api.run_scenario(sc)
    b = api.run_scenario(lag, out=tmp_path / "lag")
    d = api.compare(a, b, ["controller.p_hat[1]"])["controller.p_hat[1]"]
    assert d["max_abs"] > 1e-4          # the lagged loop differs (docs/paper-notes.md, the acceleration loop)
    assert api.compare(a, a)["controller.p_hat[1]"]["max_abs"] == 0.0
    text = b.metadata["rerun"]["scenario_text"]
    assert 'from = "plant.ddphi_lag"' in text and 'from = "plant.ddphi"\n' not in text
    again = api.run_scenario(armcosim.rerun_scenario(tmp_path / "lag" / "run.json"))
    assert np.array_equal(again.data, b.data)


def test_compare_refuses_different_grids(fmu_dir):
    sc = api.with_experiment(api.load_scenario(CASE1), stop=0.01)
    a = api.run_scenario(sc)
    b = api.run_scenario(api.with_experiment(sc, stop=0.02))
    with pytest.raises(ValueError, match="different time grids"):
        api.compare(a, b)


def test_overlay_draws_each_run_with_its_overrides_and_events(fmu_dir, tmp_path):
    case4a = ROOT / "scenarios" / "fotouhi_case4a.toml"
    sc = api.with_experiment(api.load_scenario(case4a), stop=6.3)        # the first event is at 6.283 s
    a = api.run_scenario(sc, out=tmp_path / "a")
    b = api.run_scenario(api.with_parameters(sc, {"controller.alpha": 0.8}), out=tmp_path / "b")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        figs = api.overlay([tmp_path / "a", tmp_path / "b"], ["controller.p_hat[2]", "plant.phi"])
    ax = figs[0].axes[0]
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
    assert len(lines) == 2
    assert np.array_equal(lines[0].get_ydata(), a["controller.p_hat[2]"])
    assert np.array_equal(lines[1].get_ydata(), b["controller.p_hat[2]"])
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("controller.alpha=0.8" in s for s in labels) and len(labels) == 2
    vlines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2 and ln.get_xdata()[0] == ln.get_xdata()[1]]
    assert sorted({float(v.get_xdata()[0]) for v in vlines}) == [6.283]
    assert ax.get_ylabel() == "p_hat[2] [kg]" and ax.get_xlabel() == "time [s]"
    assert len(figs[1].axes[0].get_lines()) >= 4      # phi[1], phi[2] of two runs (+ event marks)
    with pytest.raises(KeyError, match="not recorded in any of the runs"):
        api.overlay([a], ["controller.nothing"])


def test_the_code_blocks_of_docs_api_md_run(fmu_dir, tmp_path):
    import re
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "api.md").read_text(), flags=re.S)
    assert len(blocks) >= 2
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    code = "\n".join(blocks) + "\nassert result.final('controller.p_hat[2]') > 2.0\nassert len(table) == 3\n"
    done = subprocess.run([sys.executable, "-W", "error", "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "plant.m_b=2.5" in done.stdout and (tmp_path / "runs" / "heavier" / "run.json").is_file()
    again = subprocess.run([sys.executable, "-W", "error", "-c", code], cwd=tmp_path, capture_output=True,
                           text=True, timeout=300)                  # a reader runs the page twice
    assert again.returncode == 0, again.stdout + again.stderr
    if importlib.util.find_spec("pandas") is not None:       # SweepResult.to_pandas (test extra has pandas)
        assert "final:controller.e_x" in done.stdout
    else:                                                    # a plain install: one line naming the extra
        assert "needs pandas: pip install 'armcosim[pandas]'" in done.stdout


def test_documented_example_passes_every_check_against_our_fmus(fmu_dir, tmp_path):
    # what a reader who copies the example gets from `armcosim validate` (it named a 'label' no FMU has)
    import re

    from armcosim.master import check_scenario
    example = re.search(r"## A complete example\n\n```toml\n(.*?)```", (ROOT / "docs" / "scenario-format.md").read_text(), re.S).group(1)
    path = tmp_path / "example.toml"
    path.write_text(example)
    system = check_scenario(path, fmu_path=[fmu_dir])
    assert [c.name for c in system.components] == ["plant", "trajectory", "controller"]


@pytest.mark.extra("pandas", "pandas")                  # the README's block calls to_pandas
def test_the_python_block_of_the_readme_runs(fmu_dir, tmp_path):
    import re
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    assert blocks
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    for _ in range(2):                                        # a reader runs it twice: the PNGs exist then
        done = subprocess.run([sys.executable, "-W", "error", "-c", "\n".join(blocks)], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stdout + done.stderr
        assert "plant.m_b=2.5" in done.stdout and "(2001, 10)" in done.stdout
        assert (tmp_path / "runs" / "py" / "controller.p_hat[2].png").is_file()


def test_run_scenario_of_a_scenario_object_takes_the_documented_overrides(fmu_dir):
    # docs/api.md: run_scenario(scenario_or_path, stop=, step=, algorithm=, set=, ...); a Scenario object
    # raised TypeError. Oracle: the same overrides given with the file's path (the loader's route).
    sc = armcosim.load_scenario(CASE1)
    kw = dict(stop=0.05, step=0.0005, set={"plant.m_b": 2.5})
    a = armcosim.run_scenario(sc, **kw)
    b = armcosim.run_scenario(CASE1, **kw)
    assert np.array_equal(a.data, b.data)                                  # bit-identical
    assert a.overrides == b.overrides and a.label == b.label
    assert a.time[-1] == 0.05 and len(a.time) == 101
    with pytest.raises(armcosim.ScenarioError, match=r"plant.m_b: expected a float >= 0"):
        armcosim.run_scenario(sc, set={"plant.m_b": -1.0})               # checked as a file's override is
    with pytest.raises(TypeError, match="fmu_path needs a scenario path"):
        armcosim.run_scenario(sc, fmu_path=[fmu_dir])


def test_load_scenario_checks_against_the_fmus_as_validate_does(fmu_dir):
    # a misspelt parameter passed armcosim.load_scenario and failed only at run time
    for load in (armcosim.load_scenario, api.load_scenario):
        with pytest.raises(ScenarioError, match=r"override plant\.mb: TwoLinkArm\.fmu has no variable 'mb' "
                                                r"\(did you mean 'm_b'\?\)"):
            load(CASE1, set={"plant.mb": 1.0})
        with pytest.raises(ScenarioError, match=r"plant\.m_b: expected a float >= 0"):
            load(CASE1, set={"plant.m_b": -1.0})
    sc = armcosim.load_scenario(CASE1, set={"plant.mb": 1.0}, check=False)       # the file-level reader only
    assert sc.overrides == {"set": {"plant.mb": 1.0}}
    text = CASE1.read_text().replace("m_b = ", "mb = ", 1)                      # and from TOML text alike
    assert "mb = " in text
    with pytest.raises(ScenarioError, match=r"has no variable 'mb'"):
        api.load_scenario_text(text, path=CASE1)
    assert api.load_scenario_text(text, path=CASE1, check=False).path.name == CASE1.name
