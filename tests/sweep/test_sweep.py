"""Sweeps: design parsing (unit), and case 1 on a process pool and on a dask LocalCluster.

The integration sweeps run case 1 shortened to ``--stop 0.5`` s (500 steps instead of
12 566) to keep this folder under a minute or two on 2 cores; the metrics that need a
longer run (``max_abs_e_after_1s``) are nan there, which the tests check too.
"""
from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest

from armcosim import sweep as sw
from armcosim.sweep.table import read_table

CASE1 = "fotouhi_case1.toml"
STOP = 0.5          # s: shortened case 1 (see the module docstring)


# --------------------------------------------------------------------------- unit: design


@pytest.mark.unit
def test_grid_is_inclusive_and_counts_from_a():
    pts = sw.design({"controller.gamma0[2]": "150:200:10"})
    assert [p["controller.gamma0[2]"] for p in pts] == [150, 160, 170, 180, 190, 200]
    assert all(isinstance(p["controller.gamma0[2]"], int) for p in pts)
    # float grid: a + k*step, cleaned to 12 significant digits, end point included
    vals = [p["plant.m_b"] for p in sw.design({"plant.m_b": "0.1:0.5:0.1"})]
    assert vals == [0.1, 0.2, 0.3, 0.4, 0.5]
    assert [p["x.y"] for p in sw.design({"x.y": "1:0:-0.5"})] == [1.0, 0.5, 0.0]


@pytest.mark.unit
def test_list_and_single_value():
    assert [p["a.b"] for p in sw.design({"a.b": "[1.5, 2, true]"})] == [1.5, 2, True]
    assert [p["a.b"] for p in sw.design({"a.b": "3.25"})] == [3.25]
    assert [p["a.b"] for p in sw.design({"a.b": [4.0, 5.0]})] == [4.0, 5.0]     # Python API


@pytest.mark.unit
def test_random_draws_are_seeded_and_per_name():
    a = sw.design({"plant.m_b": "normal(2,0.1)x64"}, seed=7)
    b = sw.design({"plant.m_b": "normal(2, 0.1) x 64"}, seed=7)
    c = sw.design({"plant.m_b": "normal(2,0.1)x64"}, seed=8)
    assert a == b and a != c and len(a) == 64
    x = np.array([p["plant.m_b"] for p in a])
    # 64 draws of N(2, 0.1): the sample mean is within 4 standard errors (0.05) of 2
    assert abs(x.mean() - 2.0) < 4 * 0.1 / 8 and 0.05 < x.std() < 0.2
    # adding another random variable does not change the draws of the first one
    both = sw.design({"plant.m_b": "normal(2,0.1)x64", "plant.m_a": "uniform(3,5)x64"}, seed=7)
    assert [p["plant.m_b"] for p in both] == list(x)
    u = np.array([p["plant.m_a"] for p in both])
    assert u.min() >= 3.0 and u.max() < 5.0


@pytest.mark.unit
def test_grids_times_random_samples():
    pts = sw.design({"controller.gamma0[2]": "150:200:10", "controller.gamma0[1]": "[300, 400]",
                     "plant.m_b": "normal(2,0.1)x4"}, seed=1)
    assert len(pts) == 6 * 2 * 4
    # first --vary slowest, random sample index fastest; every grid point sees the same samples
    assert [p["controller.gamma0[2]"] for p in pts[:8]] == [150] * 8
    assert [p["controller.gamma0[1]"] for p in pts[:8]] == [300] * 4 + [400] * 4
    samples = [p["plant.m_b"] for p in pts[:4]]
    assert all([p["plant.m_b"] for p in pts[i:i + 4]] == samples for i in range(0, len(pts), 4))


@pytest.mark.unit
def test_specification_problems_are_collected():
    with pytest.raises(sw.SweepSpecError) as ei:
        sw.design({"plant.m_b": "normal(2,-1)x4", "plant.m_a": "uniform(3,5)x5", "x.y": "1:2:0",
                   "x.z": "gauss(1,2)x3", "nodot": "1"})
    text = str(ei.value)
    assert isinstance(ei.value, ValueError) and len(ei.value.problems) == 5, text
    for part in ("sigma >= 0", "same N", "step of the sign", "normal(mu,sigma)xN", "instance.variable"):
        assert part in text
    with pytest.raises(sw.SweepSpecError, match="NAME=SPEC"):
        sw.parse_vary("plant.m_b")


@pytest.mark.unit
def test_run_key_depends_on_values_scenario_and_fixed_overrides():
    k = sw.run_key("abc", {"plant.m_b": 2.0, "c.g": 150}, {"stop": 0.5})
    assert k == sw.run_key("abc", {"c.g": 150, "plant.m_b": 2.0}, {"stop": 0.5})     # order-free
    assert len(k) == 16
    assert k != sw.run_key("abd", {"plant.m_b": 2.0, "c.g": 150}, {"stop": 0.5})
    assert k != sw.run_key("abc", {"plant.m_b": 2.0000000000000004, "c.g": 150}, {"stop": 0.5})
    assert k != sw.run_key("abc", {"plant.m_b": 2.0, "c.g": 150}, {"stop": 1.0})


# --------------------------------------------------------------------------- integration: case 1


def _comparable(rows):
    """Rows without the wall time (nan compared as equal)."""
    out = []
    for r in rows:
        out.append({k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
                    for k, v in r.items() if k != "wall_s"})
    return out


@pytest.fixture(scope="module")
def pool_sweep(fmu_dir, scenarios_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep_pool")
    res = sw.sweep(scenarios_dir / CASE1, {"plant.m_b": "normal(2,0.1)x64"}, out=out, seed=3, stop=STOP,
                   workers=2, progress=False)
    return out, res


@pytest.mark.integration
def test_64_runs_on_the_pool(pool_sweep, scenarios_dir):
    out, res = pool_sweep
    assert (res.design_size, res.ran, res.skipped, res.failed, len(res)) == (64, 64, 0, 0, 64)
    assert [r["run"] for r in res.rows] == list(range(64))
    assert set(res.column("t_end")) == {STOP}
    m_b = res.column("plant.m_b")
    final = res.column("final:controller.p_hat[2]")
    # after 0.5 s of adaptation from 1.5 kg the estimate has moved towards each run's true
    # payload: more than halfway for every draw (case 1 reaches 5 % of m_b in about 0.3 s)
    assert np.all(np.abs(final - m_b) < 0.5 * np.abs(1.5 - m_b) + 0.02)
    assert np.all(np.isnan(res.column("max_abs_e_after_1s:controller.e[1]")))      # run shorter than 1 s
    # the summary columns are the figures of that run: run 0 again on its own, bit-identical
    import armcosim
    one = armcosim.run_scenario(scenarios_dir / CASE1, stop=STOP, set={"plant.m_b": float(m_b[0])}).data
    assert res.column("peak_abs_tau:controller.tau[1]")[0] == np.max(np.abs(one["controller.tau[1]"]))
    assert final[0] == one["controller.p_hat[2]"][-1]
    # the table on disk is the returned one
    with (out / "sweep.csv").open() as f:
        disk = list(csv.DictReader(f))
    assert len(disk) == 64 and [float(r["plant.m_b"]) for r in disk] == list(m_b)
    assert [float(r["final:controller.p_hat[2]"]) for r in disk] == list(final)      # repr round trip


@pytest.mark.integration
@pytest.mark.extra("sweep", "distributed")
def test_dask_local_cluster_gives_identical_runs(pool_sweep, scenarios_dir, tmp_path):
    _, pool = pool_sweep
    res = sw.sweep(scenarios_dir / CASE1, {"plant.m_b": "normal(2,0.1)x64"}, out=tmp_path, seed=3, stop=STOP,
                   dask=2, progress=False)
    assert (res.ran, res.failed) == (64, 0)
    # same design, same keys, bit-identical metrics: each run is deterministic wherever it runs
    assert _comparable(res.rows) == _comparable(pool.rows)


@pytest.mark.integration
def test_rerunning_the_same_sweep_runs_nothing(pool_sweep, scenarios_dir):
    out, first = pool_sweep
    before = (out / "sweep.csv").read_bytes()
    res = sw.sweep(scenarios_dir / CASE1, {"plant.m_b": "normal(2,0.1)x64"}, out=out, seed=3, stop=STOP,
                   workers=2, progress=False)
    assert (res.ran, res.skipped, len(res)) == (0, 64, 64)
    assert (out / "sweep.csv").read_bytes() == before
    # the table read back from sweep.csv is the one the first sweep returned (floats by repr)
    assert _comparable(res.rows) == _comparable(first.rows)


@pytest.mark.integration
def test_resume_runs_only_the_missing_rows(fmu_dir, scenarios_dir, tmp_path):
    kw = dict(out=tmp_path, stop=0.2, workers=0, progress=False)
    vary = {"controller.gamma0[2]": "150:200:25"}
    full = sw.sweep(scenarios_dir / CASE1, vary, **kw)
    assert full.ran == 3
    lines = (tmp_path / "sweep.journal").read_text().splitlines(keepends=True)
    (tmp_path / "sweep.journal").write_text(lines[0] + lines[1][:20])  # run 0 and a cut line: as if killed
    again = sw.sweep(scenarios_dir / CASE1, vary, **kw)
    assert (again.ran, again.skipped) == (2, 1)
    assert _comparable(again.rows)[1:] == _comparable(full.rows)[1:]
    # a different stop time is a different run (the key includes the fixed overrides): another
    # sweep, refused in this folder unless merged (issue 25), and then no row is skipped
    from armcosim.outputs import OutputError
    with pytest.raises(OutputError, match=r"different sweep: its design differs \(fixed\)"):
        sw.sweep(scenarios_dir / CASE1, vary, **{**kw, "stop": 0.1})
    other = sw.sweep(scenarios_dir / CASE1, vary, **{**kw, "stop": 0.1}, merge=True)
    assert (other.ran, other.skipped, len(other)) == (3, 0, 6)
    # and so is a different step: the runs changed, resume must not skip them
    finer = sw.sweep(scenarios_dir / CASE1, vary, **{**kw, "stop": 0.1, "step": 5e-4}, merge=True)
    assert (finer.ran, finer.skipped, len(finer)) == (3, 0, 9)
    assert sorted({r["t_end"] for r in finer.rows}) == [0.1, 0.2]


@pytest.mark.integration
def test_a_failing_run_is_recorded_and_the_others_complete(fmu_dir, scenarios_dir, tmp_path):
    # p_hat0[2] = -4 kg: with p_low[2] = -5 the estimate is never reset and the estimated
    # inertia matrix is indefinite at t = 8 ms (the controller's step fails), whatever m_b is.
    # (A value outside an FMU's declared range, m_b = -1, is refused before any run:
    # test_every_design_point_is_checked_before_the_first_run_also_in_dry_run.)
    vary = {"controller.p_low[2]": "[1.0, -5.0]", "plant.m_b": "[2.0, 2.5]"}
    res = sw.sweep(scenarios_dir / CASE1, vary, out=tmp_path, stop=0.1, workers=2, progress=False,
                   set={"controller.p_hat0[2]": -4.0}, per_run_csv=True)
    status = {(r["controller.p_low[2]"], r["plant.m_b"]): r for r in res.rows}
    assert status[(1.0, 2.0)]["status"] == "ok" and status[(1.0, 2.5)]["status"] == "ok"
    for key in ((-5.0, 2.0), (-5.0, 2.5)):
        bad = status[key]
        assert bad["status"] == "failed" and "not positive definite" in bad["message"] and bad["t_end"] < 0.01
    assert res.failed == 2 and len(res) == 4
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert len(runs) == 4          # the ok runs and the partial results of the failed steps
    assert all((tmp_path / "runs" / r / "results.csv").is_file() for r in runs)
    # --retry-failed (through the CLI) reruns exactly the failed rows: the ok rows are
    # skipped and keep their recorded wall time; the failed ones are run again (new wall
    # times) and fail again the same way (the failures are deterministic)
    before = {r["run"]: r for r in res.rows}
    cmd = [sys.executable, "-m", "armcosim.cli", "sweep", str(scenarios_dir / CASE1),
           "--vary", "controller.p_low[2]=[1.0, -5.0]", "--vary", "plant.m_b=[2.0, 2.5]",
           "--set", "controller.p_hat0[2]=-4.0", "--stop", "0.1", "--workers", "1",
           "--out", str(tmp_path), "--no-progress", "--per-run-csv"]
    plain = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert plain.returncode == 1 and "0 run now, 4 already" in plain.stdout, plain.stdout + plain.stderr
    p = subprocess.run(cmd + ["--retry-failed"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 1 and "2 run now, 2 already" in p.stdout, p.stdout + p.stderr
    after = {r["run"]: r for r in read_table(tmp_path / "sweep.csv")}
    assert after.keys() == before.keys()
    for run, row in before.items():
        assert after[run]["status"] == row["status"] and after[run]["key"] == row["key"]
        if row["status"] == "ok":
            assert after[run]["wall_s"] == row["wall_s"]
        else:
            assert after[run]["wall_s"] != row["wall_s"] and after[run]["message"] == row["message"]


@pytest.mark.integration
def test_names_are_checked_before_anything_runs(fmu_dir, scenarios_dir, tmp_path):
    with pytest.raises(sw.SweepSpecError) as ei:
        sw.sweep(scenarios_dir / CASE1, {"plant.m_bb": "[1, 2]", "ctrl.kp[1]": "[1]"}, out=tmp_path,
                 workers=0, progress=False)
    assert "did you mean 'm_b'" in str(ei.value) and "no component 'ctrl'" in str(ei.value)
    assert not (tmp_path / "sweep.csv").exists()


@pytest.mark.integration
def test_cli(fmu_dir, scenarios_dir, tmp_path):
    cmd = [sys.executable, "-m", "armcosim.cli", "sweep", str(scenarios_dir / CASE1),
           "--vary", "controller.gamma0[2]=150:200:50", "--vary", "plant.m_b=normal(2,0.1)x2",
           "--stop", "0.1", "--workers", "2", "--out", str(tmp_path), "--no-progress"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "4 runs in the design, 4 run now" in p.stdout
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "0 run now, 4 already" in p.stdout, p.stdout + p.stderr
    p = subprocess.run(cmd[:5] + ["--vary", "plant.m_b=normal(2,-1)x2", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "sigma >= 0" in p.stderr, p.stderr


@pytest.mark.fmu
def test_every_design_point_is_checked_before_the_first_run_also_in_dry_run(fmu_dir, scenarios_dir, tmp_path,
                                                                             refused_before_running):
    case1 = str(scenarios_dir / "fotouhi_case1.toml")
    args = ["sweep", case1, "--vary", "plant.m_b=[2,-1]", "--vary", "controller.kp=[200,300]",
            "--out", str(tmp_path / "sw")]
    for err in refused_before_running(args, tmp_path / "sw"):
        assert "--vary plant.m_b: run 3 (plant.m_b = -1): expected a float >= 0 (min from modelDescription)" in err
        assert "--vary controller.kp: kp is a vector of 2 elements (kp[1], kp[2]); vary its elements by name" in err
    with pytest.raises(sw.SweepSpecError, match="run 1"):
        sw.sweep(case1, {"plant.m_b": [-1.0]}, workers=0)


@pytest.mark.unit
def test_sweep_help_lists_the_metrics(capsys):
    from armcosim import cli
    with pytest.raises(SystemExit):
        cli.main(["sweep", "--help"])
    out = capsys.readouterr().out
    for metric in ("final:", "settle5:", "max_abs_e_after_1s:", "peak_abs_tau:", "max_tip_error_m",
                   "max_path_deviation_m", "resets"):
        assert metric in out, metric
