"""Fotouhi case 1: the fixed step against ``algorithm = "adaptive"``, by doStep calls for an error.

The error is that of the final m̂ (``controller.p_hat[1]``) relative to the efficient monolithic reference
(``armcosim.papers.fotouhi1999.reference_fast`` at rtol 1e-12, atol 1e-14, tighter than its defaults). Runs
use the native FMUs (``scenarios/fotouhi_case1_native.toml``: TwoLinkArmC, EllipseTrajectoryC,
AdaptiveComputedTorqueC, which offer FMU state) so that fine steps stay affordable:

* fixed step (Jacobi) at h = 1 ms / 2^j: error and doStep calls (3 per step), and the order fitted
  from the last two (first order: the error halves with h), extrapolated to the h that reaches the
  adaptive run's error (the doStep calls it would take);
* adaptive at several rtol (atol = rtol * 1e-3), ``step`` = 1 ms / ``--resolution`` (the step sizes'
  resolution), output every 10 ms (``step_max``): its error, doStep calls, accepted and rejected steps,
  and the ratio of its summed error estimate for p_hat[1] to the true error.

No timings: the comparison is the doStep count at equal error, which does not depend on the machine.
Run: ``python3 benchmarks/bench_adaptive.py [--levels 5] [--rtols 1e-4,1e-5,1e-6] [--resolution 10]``.
"""
from __future__ import annotations

import argparse
import math
import re
import tempfile
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "fotouhi_case1_native.toml"
STOP = 12.566
N1 = 12566                      # steps of 1 ms


def _with_experiment(text: str, lines: str) -> str:
    return re.sub(r"^step = 0\.001\s*$", lines, text, count=1, flags=re.M)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--levels", type=int, default=5, help="fixed steps 1 ms / 2^j, j < LEVELS")
    ap.add_argument("--rtols", default="1e-4,1e-5,1e-6")
    ap.add_argument("--resolution", type=int, default=10, help="adaptive step resolution: 1 ms / RESOLUTION")
    ap.add_argument("--check", action="store_true",
                    help="also run the fixed step at the h found for each adaptive run's error (measured, not fitted)")
    ap.add_argument("--modes", default="none,richardson", help="[experiment].extrapolation values to run")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from armcosim import run_scenario
    from armcosim.papers.fotouhi1999 import reference_fast

    ref = reference_fast.simulate(reference_fast.load_setup(SCENARIO), rtol=1e-12, atol=1e-14)
    m_ref = float(ref["p_hat"][-1, 0])
    print(f"reference final m_hat = {m_ref:.15g} (reference_fast, DOP853, rtol 1e-12, atol 1e-14)")
    text = SCENARIO.read_text()
    tmp = Path(tempfile.mkdtemp(prefix="armcosim-bench-adaptive-"))
    fixed = []
    print(f"{'run':>28} {'doStep calls':>13} {'rel. error':>11} {'accepted':>9} {'rejected':>9} {'est/true':>9}")
    def fixed_error(mult: int) -> float:
        n = N1 * mult
        p = tmp / f"fixed{mult}.toml"
        p.write_text(_with_experiment(text, f"step = {STOP / n!r}")
                     + f"\n[output]\noutput_interval = {STOP / n * mult * 10!r}\n")     # rows every 10 ms
        r = run_scenario(p)
        return abs(r.final("controller.p_hat[1]") - m_ref) / abs(m_ref)

    for j in range(args.levels):
        n = N1 * 2 ** j
        err = fixed_error(2 ** j)
        fixed.append((STOP / n, 3 * n, err))
        print(f"{'fixed h = %.4g ms' % (1e3 * STOP / n):>28} {3 * n:>13} {err:>11.3g}")
    (h1, c1, e1), (h2, c2, e2) = fixed[-2], fixed[-1]
    order = math.log(e1 / e2) / math.log(h1 / h2)
    print(f"fixed step: observed order {order:.3f} between the two finest")
    for mode, rtol in [(mo, float(x)) for mo in args.modes.split(",") for x in args.rtols.split(",")]:
        step = STOP / (N1 * args.resolution)
        every = 10 * args.resolution
        p = tmp / f"adaptive-{mode}-{rtol:g}.toml"
        p.write_text(_with_experiment(text, f"step = {step!r}\nrtol = {rtol!r}\natol = {rtol * 1e-3!r}\n"
                                            f"step_max = {step * every!r}\nextrapolation = {mode!r}").replace(
            'algorithm = "jacobi"', 'algorithm = "adaptive"') + f"\n[output]\noutput_interval = {step * every!r}\n")
        r = run_scenario(p)
        a = r.metadata["adaptive"]
        m = r.final("controller.p_hat[1]")
        err = abs(m - m_ref) / abs(m_ref)
        est = a["error_estimate"].get("controller.p_hat[1]")
        ratio = est / (m_ref - m) if est is not None and m_ref != m else float("nan")
        print("   at step_min over tol:", a["accepted_at_step_min_over_tolerance"], "est max", a.get("error_estimate_max", {}).get("controller.p_hat[1]"))
        print(f"{'%s rtol = %g' % ('adaptive' if mode == 'none' else mode, rtol):>28} {a['do_step_calls']:>13} {err:>11.3g} {a['accepted']:>9} "
              f"{a['rejected']:>9} {ratio:>9.3g}")
        # the fixed step reaching this error, from the fitted order at the finest level
        h_eq = h2 * (err / e2) ** (1 / order)
        print(f"{'':>28} fixed step for the same error: h = {h_eq * 1e3:.4g} ms, {3 * STOP / h_eq:.4g} doStep "
              f"calls ({'extrapolated' if h_eq < h2 else 'interpolated'}); h range used "
              f"{a['h_min'] * 1e3:.4g} .. {a['h_max'] * 1e3:.4g} ms")
        if args.check:
            mult = max(1, math.ceil(STOP / N1 / h_eq))
            print(f"{'':>28} measured: fixed h = {STOP / N1 / mult * 1e3:.4g} ms ({3 * N1 * mult} doStep calls): "
                  f"error {fixed_error(mult):.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
