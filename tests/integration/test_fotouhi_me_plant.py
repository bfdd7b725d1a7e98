"""Fotouhi case 1 with the plant as a model-exchange component (``scenarios/fotouhi_case1_me.toml``).

The master integrates TwoLinkArmC's derivatives with CVode (rtol = atol = 1e-10) over each
1 ms communication step, torque held: the honest test of "swap in a Modelica plant" (a plant
with no step method of its own).  Oracle: the monolithic reference (``armcosim.papers.fotouhi1999.reference``, one
continuous ODE of plant + controller, event-located resets).  The co-simulation plant's RK4
(one sub-step of 1 ms) adds its own truncation error, the ME plant's CVode does not, so the ME
run's final estimates must be at least as close to the reference as the co-simulation run's
(measured: |dm_a| 5.62e-4 vs 5.84e-4 kg, |dm_b| 8.79e-5 vs 9.28e-5 kg); what remains is the
O(h) lag of the Jacobi coupling, common to both.
"""
from __future__ import annotations

import numpy as np
import pytest

import armcosim
from armcosim.papers.fotouhi1999 import reference

pytestmark = pytest.mark.integration


def test_case1_with_the_model_exchange_plant_is_at_least_as_close_to_the_reference(fmu_dir, scenarios_dir):
    me = armcosim.run_scenario(scenarios_dir / "fotouhi_case1_me.toml")
    cs = armcosim.run_scenario(scenarios_dir / "fotouhi_case1_cplant.toml")
    setup = reference.load_setup(scenarios_dir / "fotouhi_case1_me.toml")
    ref = reference.columns(reference.simulate(setup), setup)
    assert me.metadata["components"]["plant"]["interface"] == "model-exchange"
    assert me.metadata["model_exchange"]["plant"]["method"] == "cvode"
    assert np.array_equal(me.time, ref["time"])
    for slot in ("p_hat[1]", "p_hat[2]"):
        col = f"controller.{slot}"
        d_me = abs(me.final(col) - ref[col][-1])
        d_cs = abs(cs.final(col) - ref[col][-1])
        assert d_me <= d_cs, (slot, d_me, d_cs)
        assert d_me < 5e-3 * abs(ref[col][-1])          # the co-simulation cases' 0.5 % bound
    # the two plants integrate the same equations: trajectories agree to the RK4 error
    # (measured max |dphi| 1.3e-7 rad over the run)
    for k in (1, 2):
        np.testing.assert_allclose(me[f"plant.phi[{k}]"], cs[f"plant.phi[{k}]"], atol=1e-6)
