"""SSP scenarios get line numbers in their problems (issue 16).

The oracle for a line is the SSD/SSV text itself: the 1-based index of the line that holds
the element the problem is about, found by searching the text the test wrote (not by the
parser under test). The tree that :func:`parse_xml` builds is compared with
``ElementTree.fromstring``'s.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

import armcosim
from armcosim.errors import ScenarioError
from armcosim.scenario.ssp import load_ssp, parse_xml

CASE1 = "fotouhi_case1.toml"


def _line(text: str, needle: str, *, nth: int = 1) -> int:
    hits = [i for i, ln in enumerate(text.splitlines(), start=1) if needle in ln]
    return hits[nth - 1]


def _tree(el: ET.Element):
    return (el.tag, dict(el.attrib), (el.text or "").strip(), (el.tail or "").strip(), [_tree(c) for c in el])


@pytest.mark.unit
def test_parse_xml_builds_elementtrees_tree_and_knows_each_line():
    text = ('<?xml version="1.0"?>\n<a:root xmlns:a="urn:a" xmlns:b="urn:b" x="1">\n  <a:kid b:y="2">hi</a:kid>tail\n'
            '  <plain>\n    <b:deep/>\n  </plain>\n</a:root>\n')
    root, lines = parse_xml(text.encode())
    assert _tree(root) == _tree(ET.fromstring(text))
    for el in root.iter():
        local = el.tag.split("}")[-1]
        assert lines[el] == _line(text, f":{local}" if "}" in el.tag else f"<{local}"), el.tag
    with pytest.raises(ET.ParseError, match="line 3"):
        parse_xml(b"<a>\n<b>\n</a>")


def _export(fmu_dir, scenarios_dir, tmp_path, ssv: bool) -> Path:
    from armcosim.master.ssp_export import export_ssp
    return export_ssp(scenarios_dir / CASE1, tmp_path / "case1.ssp", fmu_path=[fmu_dir], ssv=ssv)


@pytest.fixture(params=[True, False], ids=["ssv-files", "inline"])
def exported(request, fmu_dir, scenarios_dir, tmp_path) -> Path:
    """Case 1 as an SSP, parameters in resources/*.ssv files or inline in the SSD."""
    return _export(fmu_dir, scenarios_dir, tmp_path, request.param)


def _rewrite(src: Path, dst: Path, edit) -> dict[str, str]:
    """A copy of the archive with its XML members edited; returns the edited texts."""
    texts = {}
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            data = zin.read(name)
            if name.endswith((".ssd", ".ssv")):
                texts[name] = edit(name, data.decode())
                data = texts[name].encode()
            zout.writestr(name, data)
    return texts


@pytest.mark.integration
def test_problems_of_an_ssp_scenario_name_the_member_and_line(exported, tmp_path):
    def edit(name, text):
        if name == "SystemStructure.ssd":
            text = text.replace('endConnector="dphi[2]"/>', 'endConnector="dphix[2]"/>', 1)
        if name in ("SystemStructure.ssd", "resources/plant.ssv"):        # the parameter, wherever it is
            text = text.replace('<ssv:Parameter name="m_b">', '<ssv:Parameter name="m_bb">', 1)
        return text

    bad = tmp_path / "bad.ssp"
    texts = _rewrite(exported, bad, edit)
    with pytest.raises(ScenarioError) as ei:
        armcosim.check_scenario(armcosim.load_scenario(bad))
    text = str(ei.value)
    ssd = texts["SystemStructure.ssd"]
    member = "resources/plant.ssv" if "resources/plant.ssv" in texts else "SystemStructure.ssd"
    ssv = texts[member]
    conn = _line(ssd, 'endConnector="dphix[2]"')
    assert f"bad.ssp: line {conn} of SystemStructure.ssd: [[connections]] #" in text, text
    assert "has no variable 'dphix[2]' (did you mean 'dphi[2]'?)" in text
    par = _line(ssv, 'name="m_bb"')
    assert f"bad.ssp: line {par} of {member}: [components.plant].parameters.m_bb" in text, text


@pytest.mark.integration
def test_file_level_problems_of_an_ssp_name_the_line(fmu_dir, scenarios_dir, tmp_path):
    def edit(name, text):
        if name == "SystemStructure.ssd":
            text = text.replace("</ssd:Connections>",
                                '<ssd:Connection startElement="plant" startConnector="phi[1]" endElement="controller"'
                                ' endConnector="phi_d[1]"><ssc:LinearTransformation factor="2"/></ssd:Connection>\n'
                                "</ssd:Connections>", 1)
        if name == "resources/controller.ssv":
            text = text.replace('<ssv:Real value="', '<ssv:Real value="x', 1)
        return text

    bad = tmp_path / "bad2.ssp"
    texts = _rewrite(_export(fmu_dir, scenarios_dir, tmp_path, True), bad, edit)
    with pytest.raises(ScenarioError) as ei:
        load_ssp(bad)
    text = str(ei.value)
    ssd, ssv = texts["SystemStructure.ssd"], texts["resources/controller.ssv"]
    assert f"SystemStructure.ssd: line {_line(ssd, 'LinearTransformation')}: ssd:Connection plant.phi[1] -> " \
           "controller.phi_d[1]: transformations (LinearTransformation) are not supported" in text, text
    # the problem is on the ssv:Parameter element whose value is bad (the line above its typed child)
    par = _line(ssv, '<ssv:Real value="x') - 1
    assert f"resources/controller.ssv: line {par}: ssd:Component 'controller': parameter " in text, text
