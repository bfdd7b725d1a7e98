"""One truth, Ge 2000 (issue 24, finding 2): the controllers' p_true is a copy of the plant's P,
which no parameter connection can carry (P is computed in the plant); a scenario whose two
disagree gets one warning naming both. Oracle: P of section 4 from the physical data, written
out here from the paper's formulas (p1 = I1 + m1 l1^2 + I2 + m2 (d1^2 + l2^2), ...).
"""
from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from armcosim.errors import ScenarioWarning
from armcosim.master import check_scenario

pytestmark = [pytest.mark.fmu]

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
# section 4: m1 = m2 = 0.1, I1 = I2 = 0.3, l1 = l2 = 0.15, M2 = 0.2, g = 9.8, d1 = d2 = 0.3
PHYSICAL = [0.3 + 0.1 * 0.15 ** 2 + 0.3 + 0.1 * (0.3 ** 2 + 0.15 ** 2), 0.1 * 0.3 * 0.15, 0.3 + 0.1 * 0.15 ** 2,
            (0.1 * 0.15 + 0.1 * 0.3) * 9.8, 0.1 * 0.15 * 9.8, 0.2 * 0.3, 0.2 * 0.3]


@pytest.mark.parametrize("name", ["ge_model_based", "ge_rbf"])
def test_physical_plant_with_the_printed_p_true_warns(fmu_dir, name):
    path = SCENARIOS / f"{name}.toml"
    with pytest.warns(ScenarioWarning, match=r"controller\.p_true = \[0\.6, 0\.04, .*\] but the plant's P is "
                                             r"\[0\.6135, 0\.0045, 0\.30225, 0\.441, 0\.147, 0\.06, 0\.06\]"):
        check_scenario(path, set={"plant.use_paper_P": False})
    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioWarning)
        check_scenario(path, set={"plant.use_paper_P": False, "controller.p_true": PHYSICAL})
        check_scenario(path)                      # as shipped: the printed P on both sides
