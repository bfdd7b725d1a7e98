"""Run one resolved armcosim system in other co-simulation hosts, and in our master the way
those hosts step it.

The hosts (Ecos through ecospy and the ``ecos`` binary, libcosim through libcosimpy) step
every FMU from ``t_k`` with the inputs set from the outputs read right after the previous
step: plain Jacobi, *without* resolving direct feedthrough at communication points (the
controller's ``tau`` is read before its new ``phi`` is set). Our master's ``"jacobi"``
propagates along feedthrough at every communication point, so for the comparison
:func:`run_master_sampled_jacobi` runs our :class:`~armcosim.master.Execution` with a
plan that reads every output first and then sets every input (the hosts' order), and the
master's own initial exchange.

Every runner takes a resolved :class:`~armcosim.master.System` (names bound to value
references by the master), so all of them run exactly the same components, parameters
and connections, and returns ``{"time": array, "controller.p_hat[1]": array, ...}`` at the
communication points ``t_k = k h`` for the requested variables.

:func:`build_c_host` compiles ``fmi2_host.c``, a minimal FMI 2.0 host in C (no Python in it).

Test and benchmark code, not part of the installed package: the test session has ``tools/``
on ``sys.path`` (``pythonpath`` in pyproject's pytest options), a benchmark puts it there.
"""
from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from armcosim.master.fmi import hostenv
from armcosim.master import Execution, Plan, check_scenario

ESTIMATES = ("controller.p_hat[1]", "controller.p_hat[2]")


def system_of(scenario: Path, fmu_dir: Path, *, stop: float | None = None):
    return check_scenario(scenario, fmu_path=[fmu_dir], stop=stop, algorithm="jacobi")


def _typed_values(info):
    """(name, vr, type, python value) of every value the master sets at initialisation."""
    return [(v.name, v.vr, v.type, value) for v, value, _ in info.start_values]


# ------------------------------------------------------------------------------ our master


def sampled_jacobi_plan(system) -> Plan:
    """Read every exchanged output, then set every connected input, then step all: the
    master's ``"jacobi-sampled"`` algorithm, which is what Ecos and libcosim do."""
    from armcosim.master.algorithms import get_algorithm
    return get_algorithm("jacobi-sampled").plan(system)


def run_master_sampled_jacobi(system, names=ESTIMATES) -> dict[str, np.ndarray]:
    ex = Execution(system, plan=sampled_jacobi_plan(system), progress=False)
    with ex:
        result = ex.run()
    return {"time": np.asarray(result.data["time"]), **{n: np.asarray(result.data[n]) for n in names}}


def run_master(system, names=ESTIMATES) -> dict[str, np.ndarray]:
    ex = Execution(system, progress=False)
    with ex:
        result = ex.run()
    return {"time": np.asarray(result.data["time"]), **{n: np.asarray(result.data[n]) for n in names}}


# ------------------------------------------------------------------------------ Ecos (ecospy)


def fill_ecos_structure(ss, system, parameter_set: str = "armcosim") -> None:
    """Add the resolved system's FMUs, connections and start values (as the parameter set
    ``parameter_set``) to an ecospy ``EcosSimulationStructure``."""
    params = {}
    for info in system.components:
        ss.add_model(info.name, str(info.fmu_path))
        for name, _, typ, value in _typed_values(info):
            params[f"{info.name}::{name}"] = {"Real": float, "Integer": int, "Boolean": bool}[typ](value)
    for lk in system.links:
        ss.make_real_connection(f"{lk.source[0]}::{lk.source[1]}", f"{lk.target[0]}::{lk.target[1]}")
    ss.add_parameter_set(parameter_set, params)


def run_ecospy(system, names=ESTIMATES) -> dict[str, np.ndarray]:
    """Ecos in-process: ``EcosSimulationStructure`` built from the resolved system."""
    hostenv.load_tbb()          # ecospy's libecosc.so links libtbb.so.12 (the tbb wheel's)
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level("warn")
    exp = system.experiment
    n = exp.n_steps
    rows = np.empty((n + 1, len(names)))
    times = np.empty(n + 1)
    with EcosSimulationStructure() as ss:
        fill_ecos_structure(ss, system)
        ids = [n.replace(".", "::", 1) for n in names]
        with EcosSimulation(structure=ss, step_size=exp.step) as sim:
            sim.init(exp.start, parameter_set="armcosim")
            for k in range(n + 1):
                if k:
                    sim.step(1)
                times[k] = sim.get_time()
                rows[k] = [sim.get_real(i) for i in ids]
            sim.terminate()
    return {"time": times, **{nm: rows[:, i] for i, nm in enumerate(names)}}


def ecos_stepping_time(system, names=()) -> tuple[float, dict[str, float]]:
    """Ecos in-process on the resolved system, for the benchmarks: the structure built and
    initialised, then the wall time (s) of ``sim.step(N)`` alone (all N steps in one call),
    and the values of ``names`` ("instance.variable") after it."""
    import time

    hostenv.load_tbb()
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level("warn")
    exp = system.experiment
    with EcosSimulationStructure() as ss:
        fill_ecos_structure(ss, system)
        with EcosSimulation(structure=ss, step_size=exp.step) as sim:
            sim.init(exp.start, parameter_set="armcosim")
            t0 = time.perf_counter()
            sim.step(exp.n_steps)
            wall = time.perf_counter() - t0
            values = {n: sim.get_real(n.replace(".", "::", 1)) for n in names}
            sim.terminate()
    return wall, values


# ------------------------------------------------------------------------------ ecos binary


def ecos_executable(work: Path) -> Path:
    """An executable copy in ``work`` of the ``ecos`` binary shipped in the ecospy wheel
    (which installs it without the execute bit): :func:`armcosim.master.fmi.hostenv.ecos_executable`."""
    return hostenv.ecos_executable(work)


def with_tbb(env: dict | None) -> dict:
    """``env`` (default: ours) with the folder of the ``tbb`` wheel's libtbb.so.12 on
    LD_LIBRARY_PATH (the ecos binary links it), the same folder
    :func:`armcosim.master.fmi.hostenv.ecos_environment` uses."""
    env = dict(os.environ if env is None else env)
    env["LD_LIBRARY_PATH"] = os.pathsep.join(
        p for p in (str(hostenv.tbb_library().parent), env.get("LD_LIBRARY_PATH", "")) if p)
    return env


def run_ecos_binary(ssp: Path, work: Path, *, stop: float, step: float, env: dict | None,
                    names=ESTIMATES, parameter_set: str = "initialValues",
                    parallel: bool = False) -> tuple[dict, subprocess.CompletedProcess]:
    """``ecos simulate`` on an SSP archive; values from its CSV (printed with 6 decimals).
    ``parallel``: Ecos's default threading (one task per FMU) instead of ``--noParallel``."""
    exe = ecos_executable(work)
    cmd = [str(exe), "simulate", "--path", str(ssp), "--stopTime", repr(stop), "--stepSize", repr(step),
           "--parameterSet", parameter_set, *(() if parallel else ("--noParallel",)), "-l", "warn"]
    proc = subprocess.run(cmd, cwd=work, env=with_tbb(env), capture_output=True, text=True, timeout=600)
    out = {}
    csvs = sorted(work.glob("*.csv"))
    if proc.returncode == 0 and csvs:
        with open(csvs[0], newline="") as f:
            rows = list(csv.reader(f))
        head = [h.strip() for h in rows[0]]
        data = np.array([[float(x) for x in r] for r in rows[1:] if r])
        out["time"] = data[:, head.index("time")]
        for nm in names:
            inst, var = nm.split(".", 1)
            out[nm] = data[:, head.index(f"{inst}::{var}[REAL]")]
    return out, proc


# ------------------------------------------------------------------------------ libcosim


def run_libcosim(system, names=ESTIMATES) -> dict[str, np.ndarray]:
    """libcosim's fixed-step algorithm through libcosimpy (time in integer nanoseconds)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    exp = system.experiment
    step_ns = round(exp.step * 1e9)
    if abs(step_ns - exp.step * 1e9) > 1e-6:
        raise ValueError(f"step {exp.step} s is not a whole number of nanoseconds")
    ex = CosimExecution.from_step_size(step_ns)
    index = {}
    for info in system.components:
        index[info.name] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(info.fmu_path), instance_name=info.name))
        for name, vr, typ, value in _typed_values(info):
            setter = {"Real": ex.real_initial_value, "Integer": ex.integer_initial_value,
                      "Boolean": ex.boolean_initial_value}[typ]
            if not setter(index[info.name], vr, {"Real": float, "Integer": int, "Boolean": bool}[typ](value)):
                raise RuntimeError(f"libcosim refused the initial value {info.name}.{name} = {value!r}")
    for lk in system.links:
        a, b = system.component(lk.source[0]), system.component(lk.target[0])
        rc = ex.connect_real_variables(index[a.name], a.variables[lk.source[1]].vr,
                                       index[b.name], b.variables[lk.target[1]].vr)
        if rc != 0:
            raise RuntimeError(f"libcosim refused the connection {lk.source} -> {lk.target}")
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    picks = []
    for nm in names:
        inst, var = nm.split(".", 1)
        picks.append((index[inst], system.component(inst).variables[var].vr))
    n = exp.n_steps
    rows = np.empty((n, len(names)))
    for k in range(n):
        if not ex.step(1):
            raise RuntimeError(f"libcosim step {k} failed: {ex.status()}")
        rows[k] = [obs.last_real_values(i, [vr])[0] for i, vr in picks]
    t = exp.start + exp.step * np.arange(1, n + 1)
    return {"time": t, **{nm: rows[:, i] for i, nm in enumerate(names)}}


# ------------------------------------------------------------------------------ comparison


def relative_difference(a: dict, b: dict, names=ESTIMATES, *, align: str = "end") -> tuple[float, str]:
    """max_k |a_k - b_k| / max_k |a_k| over the common communication points (aligned at the
    end: a host may start its record at t_0 or t_1), and the worst variable."""
    worst, which = 0.0, ""
    for nm in names:
        x, y = np.asarray(a[nm]), np.asarray(b[nm])
        m = min(len(x), len(y))
        x, y = (x[-m:], y[-m:]) if align == "end" else (x[:m], y[:m])
        d = float(np.max(np.abs(x - y)) / max(np.max(np.abs(x)), 1e-300))
        if d > worst or not which:
            worst, which = d, nm
    return worst, which


def probe_initial_outputs(fmu_dir: Path) -> list[str]:
    """FMUs whose outputs in initialisation mode are not the initial values (FMI 2.0 requires
    InitialUnknowns to be computed from the parameters there). Checked through fmpy."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    bad = []
    for name, params, out, expect in (
            ("TwoLinkArm", {"phi0[1]": 0.3}, "phi[1]", lambda v: v == 0.3),
            ("TwoLinkArmC", {"phi0[1]": 0.3}, "phi[1]", lambda v: v == 0.3),
            ("EllipseTrajectory", {}, "y_d", lambda v: v != 0.0)):
        path = fmu_dir / f"{name}.fmu"
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")
        fmu.instantiate()
        try:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            for k, v in params.items():
                fmu.setReal([vr[k]], [v])
            value = fmu.getReal([vr[out]])[0]
            if not expect(value):
                bad.append(f"{name}.{out} = {value!r} in initialisation mode")
            fmu.exitInitializationMode()
            fmu.terminate()
        finally:
            fmu.freeInstance()
    return bad


C_HOST_SOURCE = Path(__file__).resolve().parent / "fmi2_host.c"


def build_c_host(out_dir: Path, *, warnings_as_errors: bool = True) -> Path:
    """Compile :data:`C_HOST_SOURCE` with gcc against fmpy's FMI 2.0 headers into
    ``out_dir/fmi2_host`` (``-Wall -Wextra -Werror`` unless ``warnings_as_errors`` is false)."""
    import fmpy
    exe = Path(out_dir) / "fmi2_host"
    strict = ("-Wall", "-Wextra", "-Werror") if warnings_as_errors else ()
    subprocess.run(["gcc", "-std=gnu99", "-O2", *strict, f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    str(C_HOST_SOURCE), "-o", str(exe), "-ldl"], check=True, capture_output=True)
    return exe


def in_separate_python(code: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          timeout=600)


__all__ = ["C_HOST_SOURCE", "ESTIMATES", "build_c_host", "ecos_executable", "ecos_stepping_time", "in_separate_python", "probe_initial_outputs",
           "relative_difference", "run_ecos_binary", "run_ecospy", "run_libcosim", "run_master",
           "run_master_sampled_jacobi", "sampled_jacobi_plan", "system_of"]
