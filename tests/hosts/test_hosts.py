"""Fotouhi case 1 in other hosts: Ecos (ecospy in-process, the ``ecos`` binary) and
libcosim (libcosimpy), compared with our master stepping the same system the same way.

Wiring: ``scenarios/fotouhi_case1_lag.toml`` (the controller measures ``plant.ddphi_lag``,
which has no direct feedthrough), h = 1 ms, the full 4π s. The hosts do not resolve
direct feedthrough at communication points (the controller's ``tau`` is read before its
new ``phi`` is set), so the reference is our :class:`~armcosim.master.Execution` with the
hosts' call order (``hostlib.sampled_jacobi_plan``): every output read, then every input
set, then every FMU stepped; initial values exchanged in initialisation mode.

Tolerance: 1e-9 relative on the estimates ``controller.p_hat[1..2]`` over all
communication points. All runs evaluate the same IEEE operations in the same order; what
differs is how each host forms ``t_k`` (Ecos accumulates ``t += h``; libcosim counts
nanoseconds) and therefore the trajectory's time argument, which moves the estimates by
~1e-13 relative; 1e-9 leaves four orders of margin and still catches any one-step
difference in call order or initialisation (those move the estimates by >1e-4). The
``ecos`` binary writes its CSV with 6 decimals, so for it the tolerance is the print
resolution, 1e-6 absolute.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from subproc import report

import hostlib
from armcosim.master.fmi.hostenv import environ_for_host
from armcosim.master.ssp_export import export_ssp

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
LAG = ROOT / "scenarios" / "fotouhi_case1_lag.toml"
RTOL = 1e-9
PLANTS = ("TwoLinkArm", "TwoLinkArmC")


@pytest.fixture(scope="module")
def scenarios(tmp_path_factory) -> dict[str, Path]:
    """The lag wiring with each plant (the C one differs by the plant's fmu line only)."""
    d = tmp_path_factory.mktemp("scenarios")
    text = LAG.read_text()
    assert text.count('fmu = "TwoLinkArm.fmu"') == 1
    c = d / "fotouhi_case1_lag_cplant.toml"
    c.write_text(text.replace('fmu = "TwoLinkArm.fmu"', 'fmu = "TwoLinkArmC.fmu"'))
    return {"TwoLinkArm": LAG, "TwoLinkArmC": c}


@pytest.fixture(scope="module")
def systems(scenarios, fmu_dir):
    return {p: hostlib.system_of(s, fmu_dir) for p, s in scenarios.items()}


@pytest.fixture(scope="module")
def reference(systems):
    return {p: hostlib.run_master_sampled_jacobi(s) for p, s in systems.items()}


def test_fmus_report_initial_values_in_initialisation_mode(fmu_dir):
    """The hosts exchange initial values in initialisation mode and then step (our master
    exchanges once more after initialisation), so FMUs that reported stale outputs there
    would start the hosts' runs from a different first torque: FMI 2.0 requires the
    initial unknowns to be computed from the parameters. This used to turn any host
    mismatch into an xfail; now it is its own expectation and the comparisons are plain."""
    assert hostlib.probe_initial_outputs(fmu_dir) == []


def _check(name: str, plant: str, diff: float, which: str, tol: float) -> None:
    assert diff <= tol, f"{name} with {plant}: max relative difference {diff:.3g} in {which} (tolerance {tol:g})"


@pytest.fixture(scope="module")
def ecospy_runs(systems):
    return {p: hostlib.run_ecospy(s) for p, s in systems.items()}


@pytest.fixture(scope="module")
def libcosim_runs(systems):
    return {p: hostlib.run_libcosim(s) for p, s in systems.items()}


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.extra("hosts", "ecospy", "tbb")
def test_ecospy_in_process_matches_master(plant, ecospy_runs, reference):
    run, ref = ecospy_runs[plant], reference[plant]
    assert len(run["time"]) == len(ref["time"])
    np.testing.assert_allclose(run["time"], ref["time"], rtol=0, atol=1e-9)
    diff, which = hostlib.relative_difference(ref, run)
    _check("ecospy", plant, diff, which, RTOL)


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.extra("hosts", "libcosimpy")
def test_libcosim_matches_master(plant, libcosim_runs, reference):
    run, ref = libcosim_runs[plant], reference[plant]
    np.testing.assert_allclose(run["time"], ref["time"][1:], rtol=0, atol=1e-12)
    diff, which = hostlib.relative_difference(ref, run)      # aligned at t_1 .. t_N
    _check("libcosim", plant, diff, which, RTOL)


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.extra("hosts", "ecospy", "tbb", "libcosimpy")
def test_ecos_and_libcosim_agree(plant, ecospy_runs, libcosim_runs):
    """The two engines run our FMUs identically (no master of ours involved)."""
    diff, which = hostlib.relative_difference(libcosim_runs[plant], ecospy_runs[plant])
    assert diff <= RTOL, f"ecospy vs libcosim with {plant}: {diff:.3g} in {which}"


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.extra("hosts", "ecospy", "tbb")
def test_ecos_binary_runs_exported_ssp_with_host_env(plant, scenarios, fmu_dir, reference, tmp_path):
    ssp = export_ssp(scenarios[plant], tmp_path / "case1_lag.ssp", fmu_path=[fmu_dir])
    sysm = hostlib.system_of(scenarios[plant], fmu_dir)
    run, proc = hostlib.run_ecos_binary(ssp, tmp_path, stop=sysm.experiment.stop, step=sysm.experiment.step,
                                        env=environ_for_host())
    assert proc.returncode == 0, "ecos failed: " + report(proc)
    ref = reference[plant]
    for nm in hostlib.ESTIMATES:
        # the CSV starts at t_0 and may stop one step short of the stop time
        m = len(run[nm])
        np.testing.assert_allclose(run["time"], ref["time"][:m], rtol=0, atol=1e-9)
        err = float(np.max(np.abs(run[nm] - ref[nm][:m])))
        assert err <= 1e-6, f"ecos binary with {plant}: {nm} differs by {err:.3g} (print resolution 1e-6)"


@pytest.mark.extra("hosts", "ecospy", "tbb")
@pytest.mark.parametrize("parallel", [False, True], ids=["noParallel", "default-threading"])
def test_ecos_binary_runs_pythonfmu_ssp_with_no_environment(parallel, scenarios, fmu_dir, reference, tmp_path):
    """The pythonfmu FMUs' loader finds a Python itself (issue 13): the ``ecos`` binary runs the
    case-1 lag SSP with ``env -i PATH=/usr/bin:/bin`` and only libtbb's folder (ecos' own need) on
    LD_LIBRARY_PATH, and agrees with our jacobi-sampled to the 6 decimals of its CSV. With
    default threading each FMU is stepped on an Ecos worker thread (one pinned thread state each)."""
    ssp = export_ssp(scenarios["TwoLinkArm"], tmp_path / "case1_lag.ssp", fmu_path=[fmu_dir])
    sysm = hostlib.system_of(scenarios["TwoLinkArm"], fmu_dir)
    # libtbb alone in a folder of its own (the pip wheel puts it beside libpython, which would
    # make LD_LIBRARY_PATH look like a hint to the loader; it opens libpython by full path)
    tbb = tmp_path / "tbb"
    tbb.mkdir()
    shutil.copy2(Path(hostlib.with_tbb({})["LD_LIBRARY_PATH"]) / "libtbb.so.12", tbb)
    env = {"PATH": "/usr/bin:/bin", "LD_LIBRARY_PATH": str(tbb)}
    run, proc = hostlib.run_ecos_binary(ssp, tmp_path, stop=sysm.experiment.stop, step=sysm.experiment.step,
                                        env=env, parallel=parallel)
    assert proc.returncode == 0, "ecos failed: " + report(proc)
    ref = reference["TwoLinkArm"]
    for nm in hostlib.ESTIMATES:
        m = len(run[nm])
        assert m >= len(ref[nm]) - 1
        err = float(np.max(np.abs(run[nm] - ref[nm][:m])))
        assert err <= 1e-6, f"ecos binary without environment: {nm} differs by {err:.3g} (print resolution 1e-6)"


@pytest.mark.extra("hosts", "ecospy", "tbb")
def test_c_plant_needs_no_environment_in_the_ecos_binary(fmu_dir, tmp_path):
    """The C plant alone (open loop, constant torque) in the ecos binary with a bare environment,
    against the same system in our master (print resolution 1e-6)."""
    scenario = tmp_path / "c_plant_alone.toml"
    scenario.write_text(
        'description = "C plant alone, constant torque"\n[components.plant]\nfmu = "TwoLinkArmC.fmu"\n'
        "[components.plant.parameters]\nphi0 = [-0.13744787850815865, 1.8456920838112136]\n"
        "tau = [40.0, 10.0]\n[experiment]\nstart = 0.0\nstop = 0.5\nstep = 0.001\n")
    ssp = export_ssp(scenario, tmp_path / "c_plant_alone.ssp", fmu_path=[fmu_dir])
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
    names = ("plant.phi[1]", "plant.phi[2]")
    run, proc = hostlib.run_ecos_binary(ssp, tmp_path, stop=0.5, step=0.001, env=env, names=names)
    assert proc.returncode == 0, report(proc)
    ref = hostlib.run_master(hostlib.system_of(scenario, fmu_dir), names=names)
    for nm in names:
        m = len(run[nm])
        assert float(np.max(np.abs(run[nm] - ref[nm][:m]))) <= 1e-6
