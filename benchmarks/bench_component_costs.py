"""Component costs, side by side: the ratios that used to be asserted in timed unit tests.

Each figure is a median of ``--repeats`` interleaved measurements in one process; the
printed numbers are ratios, which survive a loaded machine better than absolute times.

1. Plant ``doStep`` through fmpy's FMI C API: pythonfmu ``TwoLinkArm`` against the
   hand-written C ``TwoLinkArmC`` (3000 steps of 1 ms, same inputs).
2. Plant time inside the master, Fotouhi case 1 (``fotouhi_case1`` vs ``fotouhi_case1_cplant``,
   ``--stop`` s): ``components.plant.time_s`` of the run metadata.
3. Ge controllers in the co-simulation: controller time per step of ``ge_rbf`` against
   ``ge_model_based`` (``--stop`` s), from ``components.controller.time_s``.
4. The RBF law's arithmetic: vectorised control + weight update against the model-based law
   (34)+(42), and the element-by-element update loop against the vectorised one.

Run: ``python3 benchmarks/bench_component_costs.py [--repeats 5] [--stop 2.0]``.
(Previously tests: test_c_plant_is_faster, test_plant_alone_speed_ratio, the cost check of
test_side_by_side_with_the_model_based_controller, test_vectorised_update_is_cheap.)
"""
from __future__ import annotations

import argparse
import ctypes
import os
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def build_fmus(out: Path) -> None:
    subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", str(out), "--quiet", "--no-validate"],
                   check=True, timeout=600)
    os.environ["ARMCOSIM_FMU_PATH"] = str(out)


def plant_dostep_seconds(path: Path, n: int = 3000) -> float:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="s")
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.setReal([vr["phi0[2]"], vr["tau[1]"]], [1.2, 15.0])
    f.enterInitializationMode()
    f.exitInitializationMode()
    step, comp = f.fmi2DoStep, f.component
    t0 = time.perf_counter()
    for k in range(n):
        step(comp, ctypes.c_double(k * 1e-3), ctypes.c_double(1e-3), 1)
    dt = time.perf_counter() - t0
    f.terminate()
    f.freeInstance()
    return dt


def component_time(scenario: Path, component: str, stop: float) -> float:
    import armcosim
    r = armcosim.run_scenario(scenario, stop=stop, progress=False)
    return r.metadata["components"][component]["time_s"] / r.metadata["experiment"]["n_steps"]


def rbf_arithmetic() -> tuple[float, float]:
    """(vectorised RBF / model-based law, element loop / vectorised update), best of 5."""
    from armcosim.models import coop, coop_control as cc, coop_rbf as cr
    net = cr.paper_networks()
    rng = np.random.default_rng(7)
    q = rng.uniform(0.3, 1.6, 2)
    q, qd, qdes, qddes, qdddes = (q, rng.uniform(-1.2, 1.2, 2), q + rng.normal(scale=0.02, size=2),
                                  rng.uniform(-1.2, 1.2, 2), rng.normal(scale=3.0, size=2))
    w = rng.normal(scale=0.05, size=cr.weight_count(net))
    g = cr.PAPER_RBF_GAINS
    ph = np.array(coop.PAPER_P_HAT0)
    c0 = cr.rbf_control(q, qd, qdes, qddes, qdddes, w, 0.1, lambda_d=2.0, net=net, gains=g)
    lq, lz = net.sizes

    def rbf():
        c = cr.rbf_control(q, qd, qdes, qddes, qdddes, w, 0.1, lambda_d=2.0, net=net, gains=g)
        return w + 1e-3 * cr.weight_rates(c, g)

    def model_based():
        c = cc.adaptive_control(q, qd, qdes, qddes, qdddes, ph, 0.1, lambda_d=2.0)
        return ph + 1e-3 * cc.adaptation_rate(c.Psi_r, c.L, c.r)

    def loop():
        out = np.zeros(9 * lq + 6 * lz)
        for k in range(3):
            for j in range(2):
                for i in range(lq):
                    out[(2 * k + j) * lq + i] = g.Gamma * c0.xi[i] * c0.qddr[j] * c0.Lr[k]
                for i in range(lz):
                    out[9 * lq + (2 * k + j) * lz + i] = g.Q * c0.zeta[i] * c0.qdr[j] * c0.Lr[k]
            for i in range(lq):
                out[6 * lq + k * lq + i] = g.U * c0.xi[i] * c0.Lr[k]
        return out

    def best(f, n):
        return min(timeit.repeat(f, number=n, repeat=5)) / n

    return best(rbf, 2000) / best(model_based, 2000), best(loop, 20) / best(lambda: cr.weight_rates(c0, g), 2000)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--stop", type=float, default=2.0, help="run length of the co-simulations (s)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        fmus = Path(tmp) / "fmus"
        build_fmus(fmus)
        r_step, r_master, r_ctl, r_rbf, r_loop = [], [], [], [], []
        for _ in range(args.repeats):
            py = plant_dostep_seconds(fmus / "TwoLinkArm.fmu")
            c = plant_dostep_seconds(fmus / "TwoLinkArmC.fmu")
            r_step.append(py / c)
            py = component_time(SCENARIOS / "fotouhi_case1.toml", "plant", args.stop)
            c = component_time(SCENARIOS / "fotouhi_case1_cplant.toml", "plant", args.stop)
            r_master.append(py / c)
            rbf = component_time(SCENARIOS / "ge_rbf.toml", "controller", args.stop)
            mb = component_time(SCENARIOS / "ge_model_based.toml", "controller", args.stop)
            r_ctl.append(rbf / mb)
            a, b = rbf_arithmetic()
            r_rbf.append(a)
            r_loop.append(b)
    med = statistics.median
    print(f"median of {args.repeats} (load {' '.join(Path('/proc/loadavg').read_text().split()[:3])}):")
    print(f"  plant doStep via fmpy, Python / C:                    {med(r_step):8.1f}x")
    print(f"  plant time in the master (case 1), Python / C:        {med(r_master):8.1f}x")
    print(f"  Ge controller time per step, RBF / model-based:       {med(r_ctl):8.2f}x")
    print(f"  Ge law arithmetic, vectorised RBF / model-based:      {med(r_rbf):8.2f}x")
    print(f"  RBF weight update, element loop / vectorised:         {med(r_loop):8.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
