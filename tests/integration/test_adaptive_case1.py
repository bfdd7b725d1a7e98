"""Fotouhi case 1 under algorithm = "adaptive" (extrapolation = "richardson", master/richardson.py): issue 30's
acceptance, against the efficient monolithic reference at its tightest tolerance.

Native FMUs (TwoLinkArmC, EllipseTrajectoryC, AdaptiveComputedTorqueC: FMU state, and fast enough for a step
resolution of 10 µs), rows every 10 ms, rtol 1e-7. Oracle: ``reference_fast`` (one ODE, DOP853, rtol 1e-12,
atol 1e-14: its own error on m̂ is far below 1e-9). Measured: final m̂_a 4.45e-7 relative, the estimate of that
error 1.00 times the true one, 1.01e6 doStep calls; the fixed step reaching 4.5e-7 takes h = 3.2 µs, 1.18e7 calls
(benchmarks/bench_adaptive.py --check).
"""
from __future__ import annotations

import pytest

import armcosim
from armcosim.papers.fotouhi1999 import reference_fast

pytestmark = [pytest.mark.fmu, pytest.mark.integration, pytest.mark.slow]

STOP, N1 = 12.566, 12566


@pytest.fixture(scope="module")
def reference(scenarios_dir):
    ref = reference_fast.simulate(reference_fast.load_setup(scenarios_dir / "fotouhi_case1_native.toml"),
                                  rtol=1e-12, atol=1e-14)
    return ref["p_hat"][-1]


def _scenario(scenarios_dir, tmp_path, experiment: str, name: str):
    text = (scenarios_dir / "fotouhi_case1_native.toml").read_text()
    assert text.count("step = 0.001\n") == 1
    p = tmp_path / name
    p.write_text(text.replace("step = 0.001\n", experiment, 1) + "\n[output]\noutput_interval = 0.01\n")
    return p


def test_case1_final_estimate_within_1e6_and_the_run_knows_its_error(fmu_dir, scenarios_dir, tmp_path, reference):
    """Final m̂_a and m̂_b within 1e-6 relative; the run.json estimate of m̂_a's error within a factor 3 of the
    true error (measured 1.00); fewer doStep calls than the fixed step needs for the same error: that h from the
    measured 1 ms error and first order (the fixed step's order is 1.00-1.03, measured from 1 ms to 62.5 µs in
    the benchmark and down to 3.2 µs there directly), asserted with a margin of 5."""
    path = _scenario(scenarios_dir, tmp_path, 'step = 1e-05\nalgorithm = "adaptive"\nrtol = 1e-7\natol = 1e-10\n'
                     "step_max = 0.01\n", "adaptive.toml")
    path.write_text(path.read_text().replace('algorithm = "jacobi"\n', "", 1))
    r = armcosim.run_scenario(path, fmu_path=[fmu_dir], progress=False)
    a = r.metadata["adaptive"]
    assert a["extrapolation"] == "richardson"
    errs = []
    for j in (0, 1):
        m = r.final(f"controller.p_hat[{j + 1}]")
        errs.append((reference[j] - m, abs(reference[j] - m) / abs(reference[j])))
        assert errs[-1][1] < 1e-6, (j, errs)
    est = a["error_estimate"]["controller.p_hat[1]"]
    assert 1 / 3 < est / errs[0][0] < 3, (est, errs[0])
    fixed = armcosim.run_scenario(_scenario(scenarios_dir, tmp_path, "step = 0.001\n", "fixed.toml"),
                                  fmu_path=[fmu_dir], progress=False)
    e_fixed = abs(reference[0] - fixed.final("controller.p_hat[1]")) / abs(reference[0])
    calls_fixed_same_error = 3 * N1 * e_fixed / errs[0][1]
    assert a["do_step_calls"] < calls_fixed_same_error / 5, (a["do_step_calls"], calls_fixed_same_error)
