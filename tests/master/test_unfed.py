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


def test_an_input_set_only_by_an_event_is_given_on_purpose(fmu_dir, write_scenario):
    # CGain's Boolean input bypass (start false), fed by nothing: reported unfed (strict refuses
    # it); an event that sets it says what it holds from then on, so it is not unfed any more
    base = ('[experiment]\nstop = 1.0\nstep = 0.1\n[components.src]\nfmu = "CSource.fmu"\n'
            '[components.g]\nfmu = "CGain.fmu"\n[[connections]]\nfrom = "src.y"\nto = "g.u"\n')
    plain = write_scenario(base, name="plain.toml")
    assert [(u.component, u.variable) for u in check_scenario(plain).unfed] == [("g", "bypass")]
    with pytest.raises(ScenarioError, match="bypass"):
        check_scenario(plain, strict=True)
    by_event = write_scenario(base + '[[events]]\ntime = 0.5\nset = { "g.bypass" = true }\n', name="event.toml")
    assert check_scenario(by_event).unfed == ()
    assert check_scenario(by_event, strict=True).unfed == ()
