"""The model-exchange interface of the C plant ``TwoLinkArmC``, driven by fmpy's CVode (a host nobody here wrote).

Oracles, both independent of the derivative code under test:
- energy: with no friction and no torque the arm conserves kinetic + potential energy, so the
  ``energy`` output along a CVode run at rtol 1e-11 stays at its initial value to 1e-7 J
  (the integration error; the arm swings through about two radians);
- a different integrator: the co-simulation interface (RK4 at h = 1 ms, error ~1e-10 here)
  reaches the same state at t = 1 s to 1e-7.
"""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

pytestmark = pytest.mark.fmu

START = {"phi0[1]": 0.3, "phi0[2]": -0.4, "dphi0[1]": 0.5}


def test_offers_both_interfaces_and_validates(fmu_dir):
    path = str(fmu_dir / "TwoLinkArmC.fmu")
    md = read_model_description(path)
    assert md.coSimulation is not None and md.modelExchange is not None
    assert [d.variable.name for d in md.derivatives] == ["dphi[1]", "dphi[2]", "ddphi[1]", "ddphi[2]"]
    assert [d.variable.derivative.name for d in md.derivatives] == ["phi[1]", "phi[2]", "dphi[1]", "dphi[2]"]
    assert list(validate_fmu(path)) == []


def test_model_exchange_conserves_energy(fmu_dir):
    r = simulate_fmu(str(fmu_dir / "TwoLinkArmC.fmu"), fmi_type="ModelExchange", stop_time=2.0,
                     output_interval=0.01, relative_tolerance=1e-11, start_values=START,
                     output=["energy", "phi[1]"])
    assert np.ptp(r["phi[1]"]) > 1.0  # it really moves
    np.testing.assert_allclose(r["energy"], r["energy"][0], atol=1e-7)


def test_model_exchange_matches_the_co_simulation_interface(fmu_dir):
    names = ["phi[1]", "phi[2]", "dphi[1]", "dphi[2]"]
    start = dict(START, **{"tau[1]": 1.5, "tau[2]": -0.5, "fv[1]": 0.2})
    me = simulate_fmu(str(fmu_dir / "TwoLinkArmC.fmu"), fmi_type="ModelExchange", stop_time=1.0,
                      relative_tolerance=1e-11, start_values=start, output=names)
    cs = simulate_fmu(str(fmu_dir / "TwoLinkArmC.fmu"), fmi_type="CoSimulation", stop_time=1.0,
                      output_interval=1e-3, start_values=start, output=names)
    for n in names:
        assert me[n][-1] == pytest.approx(cs[n][-1], abs=1e-7), n
