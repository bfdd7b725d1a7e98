"""Unfed inputs on the C test FMUs (issue 24, finding 1); the Fotouhi cases: tests/integration/test_unfed_inputs.py."""
from __future__ import annotations

import pytest

from armcosim.errors import ScenarioError
from armcosim.master import check_scenario

pytestmark = [pytest.mark.fmu]


def test_an_unfed_input_without_a_start_value_is_an_error(fmu_dir, tmp_path, write_scenario):
    # nothing says what such an input holds: refused even without strict. CGain with its Boolean
    # input bypass stripped of its start value (the same binary, a rewritten modelDescription)
    import zipfile
    src = zipfile.ZipFile(fmu_dir / "CGain.fmu")
    md = src.read("modelDescription.xml").decode()
    stripped = md.replace('<Boolean start="false"/>', "<Boolean/>")
    assert stripped != md
    nostart = tmp_path / "CGain.fmu"
    with zipfile.ZipFile(nostart, "w") as z:
        for item in src.infolist():
            z.writestr(item, stripped if item.filename == "modelDescription.xml" else src.read(item))
    path = write_scenario('[experiment]\nstop = 1.0\nstep = 0.1\n[components.src]\nfmu = "CSource.fmu"\n'
                          f'[components.g]\nfmu = "{nostart}"\n[[connections]]\nfrom = "src.y"\nto = "g.u"\n')
    with pytest.raises(ScenarioError, match=r"\[components\.g\]: input 'bypass' has no start value in CGain\.fmu "
                                            r"and no connection feeds it, so its value would be undefined"):
        check_scenario(path)
    given = write_scenario(path.read_text().replace(f'fmu = "{nostart}"\n', f'fmu = "{nostart}"\n'
                                                    'parameters = { bypass = false }\n'), name="given.toml")
    assert check_scenario(given, strict=True).unfed == ()
