"""What a compiled stepping loop would save on native FMUs: our master's Python loop against
the same plan run by a small C loop (``benchmarks/compiled_loop/loop.c``), side by side.

Fotouhi case 1 with all three blocks native (``scenarios/fotouhi_case1_native.toml``),
12 566 steps of 1 ms. Both runs use the master's own set-up: the system resolved by
``check_scenario``, the instances, initialisation and the plan compiled by
:class:`~armcosim.master.Execution` (the same ``fmi2GetReal``/``fmi2SetReal``/``fmi2DoStep``
calls on the same value references and store slots, in the same order). The master then
steps it in Python (``Execution.run``, every output recorded); the prototype hands the
compiled plan to ``run_loop`` in C, which makes the same calls for all steps and writes
the same recording rows. The rows are checked to be bit-identical to the master's.

Timed is the stepping loop only (initialisation excluded on both sides: for the master
``Execution.run`` minus a run of 0 steps, measured the same way). Medians of ``--repeats``,
interleaved. This is a prototype in the benchmarks, built on the master's private
compiled plan, not a master feature: it handles Real variables, one rate, no events and no
observers, which is what a native fast path of the master would cover.

Run: ``python3 benchmarks/bench_compiled_loop.py [--repeats 5] [--fmu-dir DIR]``.
"""
from __future__ import annotations

import argparse
import contextlib
import ctypes
import io
import statistics
import subprocess
import sys
import tempfile
import time
from ctypes import POINTER, c_double, c_int, c_long, c_size_t, c_uint, c_void_p
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_case1 import CASE1_NATIVE, build_fmus, machine  # noqa: E402


class LoopOp(ctypes.Structure):
    _fields_ = [("kind", c_int), ("fn", c_void_p), ("comp", c_void_p), ("vr", POINTER(c_uint)),
                ("n", c_size_t), ("values", POINTER(c_double)), ("gather", POINTER(c_long)), ("h", c_double)]


def compile_loop(work: Path):
    lib = work / "loop.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-fPIC", "-shared", str(Path(__file__).parent / "compiled_loop" / "loop.c"),
                    "-o", str(lib), "-lm"], check=True)
    dll = ctypes.CDLL(str(lib))
    dll.run_loop.restype = c_int
    dll.run_loop.argtypes = [POINTER(LoopOp), c_int, POINTER(LoopOp), c_int, c_double, c_double, c_long, c_long,
                             POINTER(c_double), c_long, POINTER(c_double), POINTER(c_long), POINTER(c_long)]
    return dll


def _addr(f) -> int:
    return ctypes.cast(f, c_void_p).value


def loop_ops(ex, compiled, keep) -> ctypes.Array:
    """The master's compiled ops as LoopOp structs (pointers into the same buffers)."""
    ops = (LoopOp * len(compiled))()
    for o, (ci, pre, call, post, label, names, is_step, _buf) in zip(ops, compiled):
        c = ex._comps[ci]
        if is_step:
            o.kind, o.fn, o.comp, o.h = 2, _addr(c.fn["fmi2DoStep"]), c.cc.value, c.h.value
            continue
        if label not in ("fmi2GetReal", "fmi2SetReal") or post is not None:
            raise SystemExit(f"compiled loop prototype: {label} with a post-processing step is not handled")
        f, cc, vr, nn, ptr = call.func, *call.args
        o.kind = 0 if label == "fmi2GetReal" else 1
        o.fn, o.comp, o.vr, o.n = _addr(f), cc.value, vr, nn.value
        o.values = ctypes.cast(ptr, POINTER(c_double))
        if pre is not None:                         # partial(S.take, src, None, buf)
            src = np.ascontiguousarray(pre.args[0], dtype=np.int64)
            keep.append(src)
            o.gather = src.ctypes.data_as(POINTER(c_long))
        keep.append((vr, ptr))
    return ops


def master_once(system) -> tuple[float, dict]:
    from armcosim.master import Execution
    with Execution(system, progress=False) as ex:
        result = ex.run()
    return result.metadata["wall_time_s"], result


def compiled_once(system, dll) -> tuple[float, np.ndarray, list[str]]:
    from armcosim.master import Execution
    exp = system.experiment
    N, h, t0 = exp.n_steps, exp.step, exp.start
    with Execution(system, progress=False) as ex:
        ex._layout()
        ex._extra_columns()
        if ex.record_ops or any(c.mult != 1 for c in ex._comps) or system.events:
            raise SystemExit("compiled loop prototype: record-only outputs, multirate or events are not handled")
        for c in ex._comps:
            c.h = c_double(c.mult * h)
        ex._initialize()
        prop = ex._compile(ex.plan.propagate)
        adv = ex._compile(ex.plan.advance)
        ex._spent = [0.0] * len(ex._comps)
        ex._run_ops(prop, t0)
        S = ex.S
        nS = len(S)
        rec = np.zeros((N + 1, nS + 1))
        rec[0, 0], rec[0, 1:] = t0, S
        keep: list = []
        a, p = loop_ops(ex, adv, keep), loop_ops(ex, prop, keep)
        where, at = c_long(0), c_long(0)
        sp = S.ctypes.data_as(POINTER(c_double))
        t_start = time.perf_counter()
        st = dll.run_loop(a, len(adv), p, len(prop), t0, h, 0, N, sp, nS,
                          rec.ctypes.data_as(POINTER(c_double)), ctypes.byref(where), ctypes.byref(at))
        wall = time.perf_counter() - t_start
        if st:
            raise SystemExit(f"compiled loop: status {st} at op {where.value}, step {at.value}")
        names = [f"{c}.{v}" for (c, v), _ in sorted(ex.slots.items(), key=lambda kv: kv[1])]
    return wall, rec, names


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fmu-dir", type=Path, default=None)
    args = ap.parse_args(argv)
    import logging
    logging.getLogger("armcosim").setLevel(logging.ERROR)
    from armcosim.master import check_scenario

    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="armcosim-bench-loop-") as tmp:
        tmp = Path(tmp)
        fmu_dir = args.fmu_dir
        if fmu_dir is None:
            fmu_dir = tmp / "fmus"
            with contextlib.redirect_stderr(io.StringIO()):
                build_fmus(fmu_dir)
        dll = compile_loop(tmp)
        system = check_scenario(CASE1_NATIVE, fmu_path=[fmu_dir])
        empty = check_scenario(CASE1_NATIVE, fmu_path=[fmu_dir], stop=0.0 + system.experiment.step)
        master_once(system)
        compiled_once(system, dll)                      # warm-up
        m, c, m0 = [], [], []
        for _ in range(args.repeats):
            w, result = master_once(system)
            m.append(w)
            m0.append(master_once(empty)[0])
            w, rec, names = compiled_once(system, dll)
            c.append(w)
    N = system.experiment.n_steps
    same = bool(np.array_equal(rec[:, 0], np.asarray(result.data["time"])) and
                all(np.array_equal(rec[:, 1 + i], np.asarray(result.data[n])) for i, n in enumerate(names)))
    n_comp = len(system.components)
    mm = statistics.median(m) - statistics.median(m0)
    cm = statistics.median(c)
    print(f"case 1, all native, {N} steps of 1 ms, {n_comp} FMUs, 10 FMI calls per step; medians of {args.repeats}:")
    print(f"  our master (Python loop)     {mm:7.3f} s  {1e6 * mm / N:6.2f} µs/step  "
          f"{1e6 * mm / N / n_comp:5.2f} µs per component-step")
    print(f"  compiled loop (prototype)    {cm:7.3f} s  {1e6 * cm / N:6.2f} µs/step  "
          f"{1e6 * cm / N / n_comp:5.2f} µs per component-step")
    print(f"  ratio master / compiled loop {mm / cm:6.2f}; the difference, {1e6 * (mm - cm) / N:.2f} µs/step, is the "
          f"Python loop and ctypes (the FMUs' own work is in both)")
    print(f"  recorded rows bit-identical to the master's ({len(names)} columns x {N + 1} rows): {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
