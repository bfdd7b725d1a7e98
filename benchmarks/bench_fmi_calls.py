"""Per-FMI-call costs of the three case-1 pythonfmu FMUs, this build against another, side by side.

Each FMU is instantiated once from the FMUs built from the current sources and, with
``--before DIR``, once from FMUs built by another version (main's, say) in the same process;
both are driven by the FMI calls our master makes for Fotouhi case 1, in its order (the plan of
``scenarios/fotouhi_case1.toml``: gets of the outputs, sets of the inputs, the feedthrough get,
``fmi2DoStep``), through ctypes with prebuilt arguments as the master calls them. The instances
alternate in chunks of ``--steps`` steps, ``--repeats`` times; each figure is the minimum over
the chunks of the mean time of that call (µs). The sum per block is what the block costs our
master per communication step, without the master's own bookkeeping.

Run: ``python3 benchmarks/bench_fmi_calls.py [--repeats 15] [--steps 300] [--before DIR]``.
"""
from __future__ import annotations

import argparse
import ctypes
import sys
import tempfile
import time
from pathlib import Path

from benchlib import fmus_to_measure, load_average

ROOT = Path(__file__).resolve().parents[1]

OUTS_C = ([f"p_hat[{k}]" for k in range(1, 11)] + [f"gamma[{k}]" for k in range(1, 11)]
          + ["e_Phi", "resets", "tau[1]", "tau[2]", "e[1]", "e[2]", "de[1]", "de[2]", "e_f[1]", "e_f[2]", "e_x"])
#: the calls of case 1 per block, in the master's order: (label, kind, variables)
PATTERNS = {
    "EllipseTrajectory": [
        ("get 8 outputs", "get", ["phi_d[1]", "phi_d[2]", "dphi_d[1]", "dphi_d[2]", "ddphi_d[1]", "ddphi_d[2]",
                                  "y_d", "z_d"]),
        ("doStep", "step", [])],
    "TwoLinkArm": [
        ("get 9 outputs", "get", ["phi[1]", "phi[2]", "dphi[1]", "dphi[2]", "ddphi_lag[1]", "ddphi_lag[2]",
                                  "tip_y", "tip_z", "energy"]),
        ("set tau (2)", "set", ["tau[1]", "tau[2]"]),
        ("get ddphi (2, feedthrough)", "get", ["ddphi[1]", "ddphi[2]"]),
        ("doStep", "step", [])],
    "AdaptiveComputedTorque": [
        ("set 10 inputs", "set", ["phi[1]", "phi[2]", "dphi[1]", "dphi[2]", "phi_d[1]", "phi_d[2]", "dphi_d[1]",
                                  "dphi_d[2]", "ddphi_d[1]", "ddphi_d[2]"]),
        ("get 31 outputs (9 feedthrough)", "get", OUTS_C),
        ("set ddphi (2)", "set", ["ddphi[1]", "ddphi[2]"]),
        ("doStep", "step", [])],
}


def instance(path: Path, name: str):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    return md, f


def calls(md, f, pattern):
    """The pattern's calls as ctypes calls with prebuilt arguments (``step`` takes the time)."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    dll, comp = f.dll, ctypes.c_void_p(f.component)
    out = []
    for _label, kind, names in pattern:
        refs = (ctypes.c_uint * max(len(names), 1))(*[vr[n] for n in names])
        vals = (ctypes.c_double * max(len(names), 1))(*[0.01 * (i + 1) for i in range(len(names))])
        n = ctypes.c_size_t(len(names))
        if kind == "step":
            fn = dll.fmi2DoStep
            fn.argtypes = None
            h, one = ctypes.c_double(1e-3), ctypes.c_int(1)
            out.append(lambda t, fn=fn, h=h, one=one: fn(comp, ctypes.c_double(t), h, one))
        else:
            fn = dll.fmi2GetReal if kind == "get" else dll.fmi2SetReal
            fn.argtypes = None
            out.append(lambda t, fn=fn, refs=refs, n=n, vals=vals: fn(comp, refs, n, vals))
    return out


def chunk(ops, k0: int, steps: int) -> list[float]:
    pc = time.perf_counter
    acc = [0.0] * len(ops)
    for k in range(k0, k0 + steps):
        t = k * 1e-3
        for i, op in enumerate(ops):
            t0 = pc()
            if op(t):
                raise SystemExit(f"an FMI call failed at step {k}")
            acc[i] += pc() - t0
    return [1e6 * a / steps for a in acc]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--fmu-dir", type=Path, default=None, help="use these prebuilt FMUs instead of building")
    ap.add_argument("--before", type=Path, default=None,
                    help="also FMUs built by another version (e.g. main's), as a first column")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="armcosim-bench-calls-") as tmp:
        fmu_dir = fmus_to_measure(args.fmu_dir, tmp)
        print(f"load average {load_average()}; min over {args.repeats} "
              f"chunks of {args.steps} steps (µs per call)")
        variants = ([args.before] if args.before else []) + [fmu_dir]
        print(f"{'':44s}" + ("{:>11s}".format("before") if args.before else "") + f"{'this build':>11s}")
        total = [0.0] * len(variants)
        for model, pattern in PATTERNS.items():
            fmus = [instance(d / f"{model}.fmu", f"{model}-{j}") for j, d in enumerate(variants)]
            ops = [calls(md, f, pattern) for md, f in fmus]
            best = [[float("inf")] * len(pattern) for _ in ops]
            for r in range(args.repeats):
                for j, o in enumerate(ops):
                    got = chunk(o, r * args.steps, args.steps)
                    best[j] = [min(a, b) for a, b in zip(best[j], got)]
            for i, (label, _kind, _names) in enumerate(pattern):
                print(f"  {model + ': ' + label:42s}" + "".join(f"{b[i]:11.2f}" for b in best))
            sums = [sum(b) for b in best]
            print(f"  {model + ', per step':42s}" + "".join(f"{v:11.2f}" for v in sums))
            total = [a + b for a, b in zip(total, sums)]
            for _md, f in fmus:
                f.terminate()
                f.freeInstance()
        print(f"  {'the three blocks, per step':42s}" + "".join(f"{v:11.2f}" for v in total)
              + (f"   (this build / before: {total[1] / total[0]:.2f})" if args.before else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
