"""Line numbers of scenario keys (tomllib gives none): checked against a plain line search."""
from __future__ import annotations

from pathlib import Path

import pytest

from armcosim.scenario.lines import key_lines, line_of

CASE1 = Path(__file__).resolve().parents[2] / "scenarios" / "fotouhi_case1.toml"

pytestmark = pytest.mark.unit


def _grep(text: str, start: str, after: int = 0) -> int:
    lines = text.splitlines()
    return next(i for i, line in enumerate(lines, start=1) if i > after and line.startswith(start))


def test_key_lines_of_case1():
    text = CASE1.read_text()
    lines = key_lines(text)
    plant_params = _grep(text, "[components.plant.parameters]")
    assert lines["[components.plant].parameters.m_b"] == _grep(text, "m_b = ", plant_params)
    ctrl = _grep(text, "[components.controller.parameters]")
    assert lines["[components.controller].parameters.p_hat0[1]"] == _grep(text, '"p_hat0[1]"', ctrl)
    assert lines["[experiment].step"] == _grep(text, "step = ")
    seventh = [i for i, line in enumerate(text.splitlines(), start=1) if line.startswith("[[connections]]")][6]
    assert lines["[[connections]] #7"] == seventh
    assert line_of(lines, "[[connections]] #7 (controller.tau -> plant.tau).to") == seventh + 2
    assert line_of(lines, "[components.plant].parameters.phi0[2]") == _grep(text, "phi0 = ", plant_params)
    assert line_of(lines, "override plant.m_b") is None
    assert lines["description"] == _grep(text, "description = ")
