"""Master overhead: µs per component-step, armcosim's master vs ``fmpy.ssp.simulate_ssp`` and Ecos, side by side.

The system is a ring of ``--ring`` trivial C integrators (``x' = u``, ``y = x``, no
direct feedthrough; ``tools/testfmus/c/cosim_models.c``) built with gcc in a
temporary folder, each input fed by the previous integrator's output.  The same
system is written as a scenario TOML (for us) and as an ``.ssp`` (for
``simulate_ssp``), and built directly in ecospy (Ecos, in-process).  The cost per component-step is the *marginal* cost: the
difference between a long and a short run divided by the extra component-steps,
so FMU extraction, instantiation and initialisation cancel out.  Each figure is
the median of ``--repeats`` runs; both tools are measured in the same process,
interleaved.  The FMU's own work is a multiply-add, so the figure is overhead.

Run: ``python3 benchmarks/bench_master_overhead.py [--ring 10] [--repeats 5]``.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import statistics
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

from testfmus import build_c_fmu  # noqa: E402


def write_scenario(path: Path, n: int, stop: float, step: float, fmu_dir: Path) -> Path:
    lines = [f"[experiment]\nstop = {stop!r}\nstep = {step!r}\nalgorithm = \"jacobi\"\n"]
    for i in range(n):
        x0 = 1.0 if i == 0 else 0.0
        lines.append(f"[components.i{i}]\nfmu = \"{fmu_dir / 'CIntegrator.fmu'}\"\nparameters = {{ x0 = {x0} }}\n")
    for i in range(n):
        lines.append(f"[[connections]]\nfrom = \"i{(i - 1) % n}.y\"\nto = \"i{i}.u\"\n")
    path.write_text("\n".join(lines))
    return path


def write_ssp(path: Path, n: int, fmu: Path) -> Path:
    comps = "\n".join(
        f'      <ssd:Component name="i{i}" source="resources/CIntegrator.fmu" type="application/x-fmu-sharedlibrary">'
        f'<ssd:Connectors><ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>'
        f'<ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors></ssd:Component>'
        for i in range(n))
    conns = "\n".join(f'      <ssd:Connection startElement="i{(i - 1) % n}" startConnector="y" endElement="i{i}" '
                      f'endConnector="u"/>' for i in range(n))
    ssd = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="ring">
  <ssd:System name="root">
    <ssd:Elements>
{comps}
    </ssd:Elements>
    <ssd:Connections>
{conns}
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"""
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", ssd)
        zf.write(fmu, "resources/CIntegrator.fmu")
    return path


def time_ours(scenario: Path) -> float:
    from armcosim.master import Execution, check_scenario
    t0 = time.perf_counter()
    system = check_scenario(scenario)
    with Execution(system, progress=False) as ex:
        ex.run()
    return time.perf_counter() - t0


def time_ssp(ssp: Path, stop: float, step: float) -> float:
    from fmpy.ssp.simulation import simulate_ssp
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        simulate_ssp(str(ssp), stop_time=stop, step_size=step)
    return time.perf_counter() - t0


def time_ecos(fmu: Path, n: int, stop: float, step: float) -> float:
    """Ecos (ecospy, in-process, C++ master) on the same ring: build, init, one step(N) call."""
    from armcosim.master.fmi.hostenv import import_ecospy
    import_ecospy()             # loads the tbb wheel's libtbb.so.12 first (ecospy links it)
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure
    EcosLib.set_log_level("warn")
    t0 = time.perf_counter()
    with EcosSimulationStructure() as ss:
        for i in range(n):
            ss.add_model(f"i{i}", str(fmu))
        for i in range(n):
            ss.make_real_connection(f"i{(i - 1) % n}::y", f"i{i}::u")
        ss.add_parameter_set("init", {"i0::x0": 1.0})
        with EcosSimulation(structure=ss, step_size=step) as sim:
            sim.init(0.0, parameter_set="init")
            sim.step(int(round(stop / step)))
            sim.terminate()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ring", type=int, default=10, help="number of FMUs in the ring")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, nargs=2, default=(1000, 11000), metavar=("SHORT", "LONG"),
                    help="step counts of the short and long runs")
    args = ap.parse_args(argv)
    n, h = args.ring, 1e-3
    n1, n2 = args.steps
    from armcosim.master.fmi.hostenv import HostEnvError, import_ecospy
    try:
        import_ecospy()
        with_ecos = True
    except HostEnvError as exc:
        print(f"no Ecos column: {exc}")
        with_ecos = False
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fmu = build_c_fmu("integrator", tmp)
        sc = {k: write_scenario(tmp / f"ring{k}.toml", n, k * h, h, tmp) for k in (n1, n2)}
        ssp = write_ssp(tmp / "ring.ssp", n, fmu)
        time_ours(sc[n1])  # warm-up (imports, extraction cache)
        time_ssp(ssp, n1 * h, h)
        if with_ecos:
            time_ecos(fmu, n, n1 * h, h)
        ours, theirs, ecos = [], [], []
        for _ in range(args.repeats):
            a1, a2 = time_ours(sc[n1]), time_ours(sc[n2])
            b1, b2 = time_ssp(ssp, n1 * h, h), time_ssp(ssp, n2 * h, h)
            ours.append((a2 - a1) / ((n2 - n1) * n) * 1e6)
            theirs.append((b2 - b1) / ((n2 - n1) * n) * 1e6)
            if with_ecos:
                c1, c2 = time_ecos(fmu, n, n1 * h, h), time_ecos(fmu, n, n2 * h, h)
                ecos.append((c2 - c1) / ((n2 - n1) * n) * 1e6)
    mo, mt = statistics.median(ours), statistics.median(theirs)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")
    print(f"system: ring of {n} C integrators, step {h:g} s, marginal cost between {n1} and {n2} steps, "
          f"median of {args.repeats}")
    print(f"armcosim master       : {mo:7.2f} µs per component-step   (runs: {', '.join(f'{x:.2f}' for x in ours)})")
    print(f"fmpy.ssp.simulate_ssp : {mt:7.2f} µs per component-step   (runs: {', '.join(f'{x:.2f}' for x in theirs)})")
    if with_ecos:
        me = statistics.median(ecos)
        print(f"Ecos (ecospy)         : {me:7.2f} µs per component-step   (runs: {', '.join(f'{x:.2f}' for x in ecos)})")
        print(f"ratio armcosim / Ecos = {mo / me:.1f}x (Ecos' master is C++; ours records every output every step)")
    print(f"ratio simulate_ssp / armcosim = {mt / mo:.1f}x  (target >= 3x; target <= 3 µs per component-step: "
          f"{'met' if mo <= 3 else 'not met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
