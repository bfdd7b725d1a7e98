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


@pytest.mark.parametrize("interface", ["co-simulation", "model-exchange"])
def test_a_signal_table_drives_the_plant_as_events_do(fmu_dir, tmp_path, interface):
    """Issue 27: a held signal table of the torques (CS and ME) gives bit for bit what the same changes
    written as [[events]] give (the master's older, separately tested way of setting inputs)."""
    import armcosim
    times = [0.0, 0.05, 0.1, 0.15]
    taus = [(1.0, -0.5), (-2.0, 0.25), (0.5, 1.5), (0.0, -1.0)]
    (tmp_path / "tau.csv").write_text("time,tau[1] [N.m],tau[2] [N.m]\n"
                                      + "".join(f"{t!r},{a!r},{b!r}\n" for t, (a, b) in zip(times, taus)))
    head = f"""[experiment]
stop = 0.2
step = 0.01
[components.plant]
fmu = "{fmu_dir / 'TwoLinkArmC.fmu'}"
interface = "{interface}"
[output]
variables = ["plant.phi", "plant.dphi"]
"""
    table = tmp_path / "table.toml"
    table.write_text(head.replace(f'interface = "{interface}"',
                                  f'interface = "{interface}"\ninputs = {{ file = "tau.csv", interpolation = "hold" }}'))
    events = tmp_path / "events.toml"
    events.write_text(head.replace("[output]", "parameters = { tau = [1.0, -0.5] }\n[output]") + "".join(
        f'[[events]]\ntime = {t!r}\nset = {{ "plant.tau[1]" = {a!r}, "plant.tau[2]" = {b!r} }}\n'
        for t, (a, b) in zip(times[1:], taus[1:])))
    a = armcosim.run_scenario(table, progress=False)
    b = armcosim.run_scenario(events, progress=False)
    assert np.ptp(a["plant.phi[1]"]) > 1e-3          # the torques move the arm
    for n in ("plant.phi[1]", "plant.phi[2]", "plant.dphi[1]", "plant.dphi[2]"):
        assert a[n].tobytes() == b[n].tobytes(), n
