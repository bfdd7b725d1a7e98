"""The master's compiled stepping loop (``armcosim.master.fastloop``) on the native Fotouhi cases.

``scenarios/fotouhi_case1_native.toml`` and native variants of cases 2, 3, 4a, 4b and 5 (the
scenario files with the three blocks' FMUs replaced by their C twins; 4a, 4b and 5 have
parameter events, 4a and 5 run 25 134 steps) run through the master twice: with the compiled
loop (default) and with the Python loop (``ARMCOSIM_FASTLOOP=0``).  Oracle: the Python loop,
which tests/hosts/test_native_twins.py checks against the pythonfmu blocks.  Tolerance: none,
every column bit-identical (the same FMI calls in the same order on the same doubles).
"""
from __future__ import annotations

import numpy as np
import pytest

import armcosim

pytestmark = [pytest.mark.fmu, pytest.mark.integration]

TWINS = {"EllipseTrajectory": "EllipseTrajectoryC", "AdaptiveComputedTorque": "AdaptiveComputedTorqueC",
         "TwoLinkArm": "TwoLinkArmC"}


def _native(scenarios_dir, tmp_path, case: str):
    if case == "fotouhi_case1_native":
        return scenarios_dir / f"{case}.toml"
    text = (scenarios_dir / f"{case}.toml").read_text()
    for py, c in TWINS.items():
        assert text.count(f'fmu = "{py}.fmu"') == 1, py
        text = text.replace(f'fmu = "{py}.fmu"', f'fmu = "{c}.fmu"')
    path = tmp_path / f"{case}_native.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("case", ["fotouhi_case1_native", "fotouhi_case2", "fotouhi_case3", "fotouhi_case4a",
                                  "fotouhi_case4b", "fotouhi_case5"])
def test_compiled_loop_bit_identical_on_native_cases(fmu_dir, scenarios_dir, tmp_path, monkeypatch, case):
    path = _native(scenarios_dir, tmp_path, case)
    monkeypatch.delenv("ARMCOSIM_FASTLOOP", raising=False)
    fast = armcosim.run_scenario(path, fmu_path=[fmu_dir], progress=False)
    monkeypatch.setenv("ARMCOSIM_FASTLOOP", "0")
    slow = armcosim.run_scenario(path, fmu_path=[fmu_dir], progress=False)
    assert fast.metadata["stepping_loop"] == "compiled" and slow.metadata["stepping_loop"] == "python"
    names = fast.data.dtype.names
    assert names == slow.data.dtype.names and len(fast.data) == len(slow.data) > 12000
    different = [n for n in names if not np.array_equal(fast.data[n], slow.data[n])]
    assert different == []
    assert fast.metadata["events_applied"] == slow.metadata["events_applied"]
