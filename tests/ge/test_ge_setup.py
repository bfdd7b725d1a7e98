"""``armcosim.papers.ge2000.setup.ge_inputs``: the Ge references read the scenario the master runs.

Expectations are the scenario's own numbers (copied, no tolerance), and the references'
keyword defaults, which document the same section 4.1 / 4.2 choices: run from the scenario's
inputs, the references give the same doubles as with their defaults.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from armcosim.models.coop_control import PAPER_GAINS
from armcosim.papers.ge2000.reference import sampled_reference_ge
from armcosim.papers.ge2000.setup import ge_inputs

pytestmark = pytest.mark.fmu                 # the FMUs' start values (fmu_dir)

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def test_model_based_inputs_are_the_scenario_and_the_defaults(fmu_dir):
    g = ge_inputs(SCENARIOS / "ge_model_based.toml")
    assert (g.controller, g.t_end, g.step, g.n_substeps) == ("model-based", 12.566, 0.001, 1)
    kw = g.kwargs
    assert kw["gains"] == PAPER_GAINS and kw["P_hat0"] == (0.2, 0.01, 0.4, 0.4, 0.1, 0.2, 0.2)
    assert kw["q0"] == (1.122111392896846, 0.940992144412724) and kw["parameter_set"] == "paper"
    a = sampled_reference_ge(step=g.step, t_end=0.2, **kw)
    b = sampled_reference_ge(step=1e-3, t_end=0.2)
    assert a.tobytes() == b.tobytes()


def test_rbf_inputs(fmu_dir):
    g = ge_inputs(SCENARIOS / "ge_rbf.toml", stop=1.0)
    assert g.controller == "rbf" and g.t_end == 1.0
    assert g.kwargs["grid_q"] == (10, 12) and g.kwargs["grid_z"] == (5, 6, 2, 2)
    assert g.kwargs["q_range"] == (-1.2, 1.7) and g.kwargs["gains"].Ks == (0.5, 0.5)


def test_what_the_references_cannot_express_is_refused(fmu_dir, tmp_path):
    text = (SCENARIOS / "ge_model_based.toml").read_text()
    events = tmp_path / "events.toml"
    events.write_text(text + '\n[[events]]\ntime = 1.0\nset = { "controller.k_lambda" = 10.0 }\n')
    with pytest.raises(ValueError, match="no timed events"):
        ge_inputs(events)
    assert "d2 = 0.3\n" in text
    other = tmp_path / "geometry.toml"
    # the trajectory's d2 only (its second occurrence is the trajectory's)
    i = text.index("d2 = 0.3\n", text.index("[components.trajectory]"))
    other.write_text(text[:i] + "d2 = 0.31\n" + text[i + len("d2 = 0.3\n"):])
    with pytest.raises(ValueError, match="trajectory's geometry"):
        ge_inputs(other)
