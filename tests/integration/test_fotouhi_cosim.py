"""Fotouhi 1999 through the real FMUs and our master, against the monolithic reference.

The co-simulation holds the torque and the measured acceleration over each communication
step (zero-order hold), and advances the estimates by explicit Euler with the inputs held;
the reference (``armcosim.papers.fotouhi1999.reference``) integrates the same equations as one continuous ODE
with rtol 1e-10. Their difference is therefore O(h): the tolerances below are a few times
the measured differences at h = 1 ms (stated at each assertion), and the step-halving test
checks that the difference really is first order.
"""
import numpy as np
import pytest

import armcosim
from armcosim.papers.fotouhi1999 import reference
from armcosim.papers.fotouhi1999.metrics import fotouhi_summary

pytestmark = pytest.mark.integration
PAPER_ELLIPSE = dict(y0=0.5, z0=0.5, a=0.5, b=0.23, theta=0.7853981633974483)
CASES = ("fotouhi_case1", "fotouhi_case2", "fotouhi_case3", "fotouhi_case4a", "fotouhi_case4b",
         "fotouhi_case5")


def _run(scenarios_dir, name, **kw):
    return armcosim.run_scenario(scenarios_dir / f"{name}.toml", **kw)


def _ref(scenarios_dir, name, **kw):
    return _ref_and_resets(scenarios_dir, name, **kw)[0]


def _ref_and_resets(scenarios_dir, name, set=None, **kw):
    """Reference columns and its resets [(time, slot, value)] (event-located, eqs. 32-33)."""
    setup = reference.load_setup(scenarios_dir / f"{name}.toml", **kw)
    setup.controller.update(set or {})
    res = reference.simulate(setup)
    return reference.columns(res, setup), res["resets"]


def _cosim_resets(data, slots=(1, 2)):
    """Co-simulation resets [(time, slot, value)]: where the ``resets`` counter steps, the
    slot whose estimate jumped (its value there is the reset target)."""
    t, count = data["time"], data["controller.resets"]
    out = []
    for i in np.nonzero(np.diff(count))[0] + 1:
        assert count[i] - count[i - 1] == 1, "two resets in one step"
        jumps = {k: abs(data[f"controller.p_hat[{k}]"][i] - data[f"controller.p_hat[{k}]"][i - 1])
                 for k in slots}
        k = max(jumps, key=jumps.get)
        out.append((round(float(t[i]), 9), k, float(data[f"controller.p_hat[{k}]"][i])))
    return out


@pytest.fixture(scope="module")
def case1(fmu_dir, scenarios_dir):
    ref, resets = _ref_and_resets(scenarios_dir, "fotouhi_case1")
    return _run(scenarios_dir, "fotouhi_case1").data, {**ref, "resets": resets}


def test_case1_meets_the_paper_figures(case1):
    data, _ = case1
    t = data["time"]
    i02 = np.searchsorted(t, 0.2 - 1e-9)
    # m_a^, m_b^ within 5 % of (4, 2) by t = 0.2 s (issue acceptance; paper fig. 3: ~0.5 s)
    assert abs(data["controller.p_hat[1]"][i02] - 4.0) < 0.05 * 4.0
    assert abs(data["controller.p_hat[2]"][i02] - 2.0) < 0.05 * 2.0
    s = fotouhi_summary(data, truth={"p_hat[1]": [(0.0, 4.0)], "p_hat[2]": [(0.0, 2.0)]},
                        ellipse=PAPER_ELLIPSE)
    assert max(s["max_abs_e_after_1s"]) < 1e-3                # rad
    # the tip stays within 1 mm of the prescribed path (geometric distance; the distance to
    # the desired point at the same instant, which also counts lag along the path, is ~1.1 mm
    # during the first 0.2 s of identification and below 1 mm after 1 s)
    assert s["max_path_deviation_m"] < 1e-3
    late = data["time"] >= 1.0
    tip_err = np.hypot(data["plant.tip_y"] - data["trajectory.y_d"], data["plant.tip_z"] - data["trajectory.z_d"])
    assert tip_err[late].max() < 1e-3
    assert s["resets"] == 0


def test_case1_resets_as_the_reference(case1):
    data, ref = case1
    assert _cosim_resets(data) == ref["resets"] == []


def test_case1_estimates_agree_with_the_reference(case1):
    data, ref = case1
    assert np.array_equal(data["time"], ref["time"])
    for slot in ("p_hat[1]", "p_hat[2]"):
        co, rf = data[f"controller.{slot}"], ref[f"controller.{slot}"]
        # final value within 0.5 % (issue); measured 1.5e-4 (m_a) and 5e-5 (m_b) relative
        assert abs(co[-1] - rf[-1]) < 5e-3 * abs(rf[-1])
        # whole trajectory: the largest difference is during the fast transient at
        # t = 53 ms, where the co-simulation lags the reference by about a step: measured
        # 0.041 kg (1.0 % of m_a) and 0.022 kg (1.1 % of m_b) at h = 1 ms, halving with h
        truth = {"p_hat[1]": 4.0, "p_hat[2]": 2.0}[slot]
        assert np.max(np.abs(co - rf)) < 0.02 * truth
        # after the transient (t >= 0.5 s; it still rings at t = 0.23 s) within 0.1 %
        # (measured 3.0e-4 relative for m_a, 3.2e-4 for m_b)
        late = data["time"] >= 0.5
        assert np.max(np.abs(co[late] - rf[late])) < 1e-3 * truth


def test_case1_errors_and_torques_agree_with_the_reference(case1):
    data, ref = case1
    late = data["time"] >= 0.5          # after the identification transient
    for j in (1, 2):
        e_co, e_ref = data[f"controller.e[{j}]"], ref[f"controller.e[{j}]"]
        # tracking errors are ~1e-3 rad; the O(h) difference is a few 1e-5 rad at h = 1 ms
        assert np.max(np.abs(e_co - e_ref)) < 0.05 * np.max(np.abs(e_ref))
        tau_co, tau_ref = data[f"controller.tau[{j}]"], ref[f"controller.tau[{j}]"]
        # torques depend on the estimates; after the transient within 0.5 % of the peak
        # (during it the one-step lag of the estimates moves τ by up to 0.5 N.m of 63)
        assert np.max(np.abs(tau_co[late] - tau_ref[late])) < 5e-3 * np.max(np.abs(tau_ref))


def test_difference_to_the_reference_is_first_order_in_h(fmu_dir, scenarios_dir):
    # O(h) zero-order hold: halving h should roughly halve the error (ratio near 2)
    errs = []
    for h in (4e-3, 2e-3, 1e-3):
        co = _run(scenarios_dir, "fotouhi_case1", stop=2.0, step=h).data
        rf = _ref(scenarios_dir, "fotouhi_case1", stop=2.0, step=h)
        errs.append(max(np.max(np.abs(co[f"controller.p_hat[{k}]"] - rf[f"controller.p_hat[{k}]"]))
                        for k in (1, 2)))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(1.6 < r < 2.6 for r in ratios), (errs, ratios)


def test_resolved_acceleration_beats_the_lagged_one(fmu_dir, scenarios_dir, tmp_path):
    # the two ways to close the φ̈ loop: plant.ddphi (feedthrough, resolved at each
    # communication point) vs plant.ddphi_lag (one step late). Measured at h = 1 ms, case 1:
    # final |Δm_a| + |Δm_b| to the reference 6.8e-4 (resolved) vs 9.8e-4 (lagged); the
    # transient max differs by 3 % the other way (docs/paper-notes.md has all cases)
    text = (scenarios_dir / "fotouhi_case1.toml").read_text()
    lag = tmp_path / "case1_lag.toml"
    lag.write_text(text.replace('from = "plant.ddphi"', 'from = "plant.ddphi_lag"'))
    rf = _ref(scenarios_dir, "fotouhi_case1")
    err = {}
    for label, path in (("resolved", scenarios_dir / "fotouhi_case1.toml"), ("lagged", lag)):
        co = armcosim.run_scenario(path).data
        err[label] = sum(abs(co[f"controller.p_hat[{k}]"][-1] - rf[f"controller.p_hat[{k}]"][-1])
                         for k in (1, 2))
    assert err["resolved"] < 0.8 * err["lagged"], err


def test_runs_are_bit_identical(fmu_dir, scenarios_dir):
    a = _run(scenarios_dir, "fotouhi_case3", stop=0.5).data
    b = _run(scenarios_dir, "fotouhi_case3", stop=0.5).data
    assert a.dtype == b.dtype and a.tobytes() == b.tobytes()


# final-estimate tolerance relative to the reference, per case, at h = 1 ms: 0.5 % as case 1
# (measured at most 1.7e-4 relative), except case 4a whose gains (2000, 2500) are 5-14x
# larger, so its O(h) constant is too: measured 3.5e-3 (m_a) and 7.5e-3 (m_b), 3x smaller
# at h = 0.5 ms
FINAL_RTOL = {"fotouhi_case4a": 0.015}


@pytest.mark.parametrize("name", CASES[1:])
def test_every_case_runs_and_agrees_with_the_reference(fmu_dir, scenarios_dir, name):
    data = _run(scenarios_dir, name).data
    ref, ref_resets = _ref_and_resets(scenarios_dir, name)
    # resets (count, times, slots, values) as the reference's, except case 4a (below)
    co_resets = _cosim_resets(data)
    if name == "fotouhi_case4a":
        # one reset of m_b^ to p_h = 3 at t = 12.588 s, 22 ms after m_b steps 2 -> 3; the
        # reference peaks at 3.038 there, 0.062 below p_h + δ = 3.1: the O(h) overshoot of
        # the held-input Euler update (~0.1 at h = 1 ms, see the next test) crosses it
        assert co_resets == [(12.588, 2, 3.0)] and ref_resets == []
        late = ref["time"] > 12.566
        assert 3.0 < ref["controller.p_hat[2]"][late].max() < 3.1
    else:
        assert co_resets == [] and ref_resets == []
    for slot in ("p_hat[1]", "p_hat[2]"):
        co, rf = data[f"controller.{slot}"], ref[f"controller.{slot}"]
        rtol = FINAL_RTOL.get(name, 5e-3)
        assert abs(co[-1] - rf[-1]) < rtol * abs(rf[-1]), (slot, co[-1], rf[-1])
    assert np.max(np.abs(data["controller.e[1]"][data["time"] > 1.0])) < 2e-3


def test_case4a_reset_is_an_O_h_overshoot_at_the_bound(fmu_dir, scenarios_dir):
    # docs/paper-notes.md (case 4a resets). Up to t = 12.7 s (after the transient that
    # follows the m_b step at 12.566 s): at h = 1 ms the co-simulation resets m_b^ once, at
    # h = 0.5 ms it does not; its peak approaches the reference's (3.0378) as O(h):
    # measured 3.0872 (h = 0.5 ms) and 3.0617 (h = 0.25 ms), i.e. excess 0.049 -> 0.024.
    # A defect in either reset path would show as a reset at small h or a wrong value.
    ref, ref_resets = _ref_and_resets(scenarios_dir, "fotouhi_case4a", stop=12.7)
    assert ref_resets == []
    ref_peak = ref["controller.p_hat[2]"][ref["time"] > 12.5].max()
    assert ref_peak == pytest.approx(3.0378, abs=1e-3)
    assert _cosim_resets(_run(scenarios_dir, "fotouhi_case4a", stop=12.7).data) == [(12.588, 2, 3.0)]
    excess = []
    for h in (5e-4, 2.5e-4):
        co = _run(scenarios_dir, "fotouhi_case4a", stop=12.7, step=h).data
        assert _cosim_resets(co) == []
        excess.append(co["controller.p_hat[2]"][co["time"] > 12.5].max() - ref_peak)
    assert 0 < excess[1] < excess[0] < 0.062 and 1.6 < excess[0] / excess[1] < 2.6, excess


@pytest.mark.parametrize("p_high, expected", [
    # measured: reference event times 45.78 ms; 40.79 and 54.88 ms
    (2.05, [(0.0458, 2, 2.05)]),
    (2.0, [(0.0408, 2, 2.0), (0.0549, 2, 2.0)]),
])
def test_forced_resets_agree_between_cosimulation_and_reference(fmu_dir, scenarios_dir, p_high, expected):
    # case 1 with m_b's upper bound lowered so that the identification transient (peak
    # m_b^ = 2.19) crosses p_h + δ: both reset paths run. The reference locates the crossing
    # as an ODE event and resets to p_h there (eq. 33); the co-simulation resets at the end
    # of the step in which its Euler update crossed (it leads the reference by 1-2 steps in
    # this transient; measured 1.8 ms, and 0.8 / 3.9 ms for the two resets at p_h = 2):
    # times agree to 5 steps, values exactly, counts exactly.
    over = {"p_high[2]": p_high}
    _, ref_resets = _ref_and_resets(scenarios_dir, "fotouhi_case1", stop=0.3, set=over)
    co = _run(scenarios_dir, "fotouhi_case1", stop=0.3, set={"controller.p_high[2]": p_high}).data
    co_resets = _cosim_resets(co)
    assert len(ref_resets) == len(co_resets) == len(expected)
    for (tr, kr, vr), (tc, kc, vc), (te, ke, ve) in zip(ref_resets, co_resets, expected):
        assert kr == kc == ke and vr == vc == ve
        assert tr == pytest.approx(te, abs=1e-4) and abs(tc - tr) <= 5e-3
    assert co["controller.resets"][-1] == len(expected)


def test_reference_stops_with_a_reason_when_delta_is_zero_at_a_bound(fmu_dir, scenarios_dir):
    # δ = 0: the reset value p_h is its own reset threshold, so the continuous reference would
    # reset again at the same instant forever (found by the mutation check: it hung)
    with pytest.raises(RuntimeError, match=r"p_hat\[2\] is reset to 2.0 again and again .* need delta > 0"):
        _ref_and_resets(scenarios_dir, "fotouhi_case1", stop=0.1, set={"p_high[2]": 2.0, "delta": 0.0})


def test_cli_run_and_plot_write_results_and_the_paper_figures(fmu_dir, scenarios_dir, tmp_path):
    import subprocess
    import sys
    from fmpy.util import read_csv
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "armcosim.cli", "run", str(scenarios_dir / "fotouhi_case1.toml"),
           "--out", str(out), "--stop", "0.3"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "controller.p_hat[1]" in done.stdout
    data = read_csv(str(out / "results.csv"))
    assert data.dtype.names[0] == "time" and "plant.phi[1]" in data.dtype.names
    assert data["time"][-1] == pytest.approx(0.3)
    done = subprocess.run([sys.executable, "-m", "armcosim.cli", "plot", str(out)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    pngs = sorted(p.name for p in (out / "plots").glob("*.png"))
    assert pngs == ["angle_errors.png", "angles.png", "error_norms.png", "estimates.png", "rate_errors.png",
                    "rates.png", "tip_path.png", "torques.png"]
    assert all((out / "plots" / p).stat().st_size > 10_000 for p in pngs)
    # the figures draw the recorded columns (in-process, the figures captured before saving):
    # fig. 3 the two estimates, figs. 4-8 torques, errors, angles and rates, each against time
    from matplotlib.figure import Figure
    from armcosim.plotting import plot_run
    drawn = []                       # (titles, curves) of every figure written
    savefig = Figure.savefig

    def keep(fig, fname, *args, **kwargs):
        drawn.append((" ".join(ax.get_title() for ax in fig.axes),
                      [(np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float))
                       for ax in fig.axes for ln in ax.get_lines()]))
        return savefig(fig, fname, *args, **kwargs)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Figure, "savefig", keep)
        plot_run(out, out_dir=tmp_path / "again")
    for fig_no, cols in ((3, ["controller.p_hat[1]", "controller.p_hat[2]"]),
                         (4, ["controller.tau[1]", "controller.tau[2]"]),
                         (5, ["controller.e[1]", "controller.e[2]"]),
                         (7, ["plant.phi[1]", "trajectory.phi_d[2]"]),
                         (8, ["plant.dphi[2]", "trajectory.dphi_d[1]"])):
        curves = [c for title, cs in drawn if f" fig. {fig_no})" in title for c in cs]
        assert curves, fig_no
        for c in cols:
            assert any(np.array_equal(x, data["time"]) and np.array_equal(y, data[c]) for x, y in curves), (fig_no, c)


def test_an_exported_ssp_runs_in_our_master_bit_identically(fmu_dir, scenarios_dir, tmp_path):
    from armcosim.master.ssp_export import export_ssp
    ssp = tmp_path / "case1.ssp"
    export_ssp(scenarios_dir / "fotouhi_case1.toml", ssp)
    a = armcosim.run_scenario(scenarios_dir / "fotouhi_case1.toml", stop=0.5).data
    b = armcosim.run_scenario(ssp, stop=0.5).data
    assert a.dtype.names == b.dtype.names and a.tobytes() == b.tobytes()


def test_recording_fewer_outputs_reads_fewer_and_changes_nothing(fmu_dir, scenarios_dir, tmp_path):
    # outputs that feed no connection and are not recorded are not read at all; the values
    # that are recorded must be bit-identical to a full run
    text = (scenarios_dir / "fotouhi_case1.toml").read_text()
    lean = tmp_path / "lean.toml"
    lean.write_text(text.replace("[metadata]", '[output]\nvariables = ["controller.p_hat", "plant.phi"]\n\n[metadata]')
                    .replace('summary = ["controller.p_hat[1]", "controller.p_hat[2]", "controller.e_x", "controller.e_Phi"]',
                             'summary = ["controller.p_hat[1]"]'))
    full = armcosim.run_scenario(scenarios_dir / "fotouhi_case1.toml", stop=0.5).data
    part = armcosim.run_scenario(lean, stop=0.5).data
    assert part.dtype.names == ("time",) + tuple(f"controller.p_hat[{k}]" for k in range(1, 11)) + (
        "plant.phi[1]", "plant.phi[2]")
    for name in part.dtype.names:
        assert np.array_equal(part[name], full[name]), name


def test_shortening_a_run_skips_later_events_with_a_warning(fmu_dir, scenarios_dir, caplog, tmp_path):
    import logging
    from armcosim.errors import ScenarioError
    with caplog.at_level(logging.WARNING, logger="armcosim.scenario"):
        r = armcosim.run_scenario(scenarios_dir / "fotouhi_case4a.toml", stop=1.0)
    assert r.data["time"][-1] == pytest.approx(1.0)
    assert "[[events]] #1 at t = 6.283 s is after the overridden stop 1 s: not applied" in caplog.text
    # an event outside the file's own experiment is still an error
    text = (scenarios_dir / "fotouhi_case4a.toml").read_text().replace("time = 18.850", "time = 30.0")
    bad = tmp_path / "case4a_bad_event.toml"
    bad.write_text(text)
    with pytest.raises(ScenarioError, match=r"\[\[events\]\] #3.time: expected a time within the experiment"):
        armcosim.run_scenario(bad)
