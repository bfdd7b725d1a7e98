"""The master's compiled stepping loop on the pythonfmu blocks (issue 29): every scenario, bit-identical.

Every scenario file in ``scenarios/`` (the Fotouhi cases 1-5 and their variants, the two Ge
scenarios: pythonfmu blocks alone, beside C twins, a model-exchange plant) runs through the
master twice, with the FMUs built from the current sources: with the default loop choice and
with the Python loop (``ARMCOSIM_FASTLOOP=0``). Oracle: the Python loop, which makes every FMI
call from Python as before the compiled loop took pythonfmu FMUs. Tolerance: none, every column
bit-identical (the same FMI calls in the same order on the same doubles), and the same events.
The default run must not have left the compiled loop for a pythonfmu block (the reason it gave
before issue 29); a scenario of co-simulation FMUs only (all but the model-exchange plant's) must
have taken the compiled loop, else the comparison would be empty.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import armcosim

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))

pytestmark = [pytest.mark.fmu, pytest.mark.integration]


@pytest.mark.parametrize("scenario", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_scenario_bit_identical_in_the_compiled_and_the_python_loop(fmu_dir, monkeypatch, scenario):
    monkeypatch.delenv("ARMCOSIM_FASTLOOP", raising=False)
    fast = armcosim.run_scenario(scenario, fmu_path=[fmu_dir], progress=False)
    monkeypatch.setenv("ARMCOSIM_FASTLOOP", "0")
    slow = armcosim.run_scenario(scenario, fmu_path=[fmu_dir], progress=False)
    assert slow.metadata["stepping_loop"] == "python"
    assert "pythonfmu" not in (fast.metadata["stepping_loop_reason"] or "")
    kinds = {c.get("interface") for c in fast.metadata["components"].values()}
    if kinds == {"co-simulation"}:
        assert fast.metadata["stepping_loop"] == "compiled", fast.metadata["stepping_loop_reason"]
    names = fast.data.dtype.names
    assert names == slow.data.dtype.names and len(fast.data) == len(slow.data) > 1
    different = [n for n in names if fast.data[n].tobytes() != slow.data[n].tobytes()]
    assert different == []
    assert fast.metadata["events_applied"] == slow.metadata["events_applied"]
    assert fast.metadata["status"] == slow.metadata["status"]
    assert np.isfinite(fast.data["time"]).all()
