"""SSP 1.0: export a scenario, read it with fmpy's SSP reader and Ecos, import SSPs (ours and
one written by hand to the standard) and run them in our master.

Oracles: the scenario's own run (an SSP round trip must not change a single bit of the
results, since it carries the same values as text with ``repr`` precision), fmpy's schema
validation of the SSD, and Ecos's own SSP loader.
"""
from __future__ import annotations

import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd

import armcosim
import hostlib
from armcosim.errors import ScenarioError
from armcosim.master.ssp_export import export_ssp
from armcosim.scenario.edit import toml_dumps
from armcosim.scenario.ssp import load_ssp, scenario_document_from_ssp

ROOT = Path(__file__).resolve().parents[2]
LAG = ROOT / "scenarios" / "fotouhi_case1_lag.toml"
STOP = 1.0

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def exported(fmu_dir, tmp_path_factory) -> Path:
    return export_ssp(LAG, tmp_path_factory.mktemp("ssp") / "case1_lag.ssp", fmu_path=[fmu_dir])


@pytest.fixture(scope="module")
def lag_run(fmu_dir):
    return armcosim.run_scenario(LAG, fmu_path=[fmu_dir], stop=STOP, progress=False)


def _same_results(a, b):
    names = [n for n in a.data.dtype.names]
    assert names == list(b.data.dtype.names)
    for n in names:
        assert a.data[n].tobytes() == b.data[n].tobytes(), f"{n} differs"


def test_fmpy_reads_and_validates_the_export(exported, fmu_dir):
    ssd = read_ssd(str(exported), validate=True)        # schema-validated by fmpy
    comps = {c.name: c for c in ssd.system.elements}
    assert sorted(comps) == ["controller", "plant", "trajectory"]
    assert comps["plant"].source == "resources/TwoLinkArm.fmu"
    plant = {p.name: p for p in comps["plant"].parameterBindings[0].parameterValues[0].parameters}
    doc = tomllib.loads(LAG.read_text())
    assert float(plant["phi0[2]"].value) == doc["components"]["plant"]["parameters"]["phi0"][1]
    assert plant["phi0[2]"].unit == "rad"
    # signal connections: vectors of 2, expanded; a parameter connection (plant.m_b -> controller.p_true[2])
    # is exported as the value it gives (the controller's parameter binding), not as a connection
    signals = [c for c in doc["connections"] if ".p_true[" not in c["to"]]
    assert len(signals) == len(doc["connections"]) - 2
    assert len(ssd.system.connections) == 2 * len(signals)
    ctrl = {p.name: p for p in comps["controller"].parameterBindings[0].parameterValues[0].parameters}
    assert float(ctrl["p_true[2]"].value) == doc["components"]["plant"]["parameters"]["m_b"]
    kinds = {c.name: c.kind for c in comps["plant"].connectors}
    assert kinds["tau[1]"] == "input" and kinds["ddphi_lag[1]"] == "output" and kinds["m_a"] == "parameter"
    with zipfile.ZipFile(exported) as z:
        assert {"resources/TwoLinkArm.fmu", "resources/EllipseTrajectory.fmu",
                "resources/AdaptiveComputedTorque.fmu"} <= set(z.namelist())


def test_export_has_the_annotations_omsimulator_needs(fmu_dir, tmp_path):
    # OMSimulator (issue 13) learns the system type only from its org.openmodelica annotation
    # (a FixedStepMaster with the step) and rejects a root-level ssd:Annotations; SSP 1.0 allows
    # annotations inside ssd:DefaultExperiment, where ours now is. Read back through load_ssp.
    from xml.etree import ElementTree as ET
    from armcosim.scenario.ssp import NS
    exported = export_ssp(LAG, tmp_path / "oms.ssp", fmu_path=[fmu_dir])        # the default export (issue 27)
    read_ssd(str(exported), validate=True)
    with zipfile.ZipFile(exported) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    assert root.find("ssd:Annotations", NS) is None
    ours = root.findall("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation", NS)
    assert [a.get("type") for a in ours] == ["org.armcosim.experiment"]
    master = root.find("ssd:System/ssd:Annotations/ssc:Annotation[@type='org.openmodelica']/"
                       "oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", NS)
    step = tomllib.loads(LAG.read_text())["experiment"]["step"]
    assert master is not None and float(master.get("stepSize")) == step
    assert load_ssp(exported)["experiment"]["step"] == step
    bare = export_ssp(LAG, tmp_path / "bare.ssp", fmu_path=[fmu_dir], omsimulator=False)
    with zipfile.ZipFile(bare) as z:
        assert b"org.openmodelica" not in z.read("SystemStructure.ssd")


def test_ssv_variant_validates(fmu_dir, tmp_path):
    path = export_ssp(LAG, tmp_path / "ssv.ssp", fmu_path=[fmu_dir], ssv=True)
    ssd = read_ssd(str(path), validate=True)
    binding = ssd.system.elements[0].parameterBindings[0]
    assert binding.source.endswith(".ssv") and binding.parameterValues[0].parameters


@pytest.mark.integration
def test_round_trip_through_ssp_is_bit_identical(exported, lag_run, tmp_path):
    doc, fmu_dir = scenario_document_from_ssp(exported, extract_to=tmp_path / "fmus")
    assert doc["experiment"]["step"] == 0.001 and doc["experiment"]["algorithm"] == "jacobi"
    toml = tmp_path / "from_ssp.toml"
    toml.write_text(toml_dumps(doc, header=f"imported from {exported.name}"))
    assert tomllib.loads(toml.read_text()) == doc
    _same_results(lag_run, armcosim.run_scenario(toml, fmu_path=[fmu_dir], stop=STOP, progress=False))


@pytest.mark.integration
@pytest.mark.extra("hosts", "ecospy", "tbb")
def test_ecos_runs_the_exported_ssp(exported, fmu_dir):
    """Ecos's own SSP loader (ecospy ``ssp_path=``) gives what the structure-built Ecos run gives."""
    from armcosim.master.fmi.hostenv import import_ecospy
    import_ecospy()
    from ecospy import EcosLib, EcosSimulation
    EcosLib.set_log_level("warn")
    n = round(STOP / 0.001)
    with EcosSimulation(ssp_path=str(exported), step_size=0.001) as sim:
        assert sim.init(0.0, parameter_set="initialValues")
        assert sim.get_real("plant::phi0[1]") == -0.13744787850815865
        sim.step(n)
        from_ssp = [sim.get_real(f"controller::p_hat[{k}]") for k in (1, 2)]
        sim.terminate()
    built = hostlib.run_ecospy(hostlib.system_of(LAG, fmu_dir, stop=STOP))
    assert from_ssp == [built["controller.p_hat[1]"][-1], built["controller.p_hat[2]"][-1]]


# --- an SSP written by hand to SSP 1.0: SSV files for the parameters, connectors with units,
# --- no armcosim annotation (the step comes from the FMUs' DefaultExperiment)

HAND_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="HandWritten">
  <ssd:System name="Arm" description="Fotouhi case 1 with the lagged acceleration, by hand">
    <ssd:Elements>
      <ssd:Component name="plant" source="resources/arm.fmu">
        <ssd:Connectors>
          <ssd:Connector name="tau[1]" kind="input"><ssc:Real unit="N.m"/></ssd:Connector>
          <ssd:Connector name="tau[2]" kind="input"><ssc:Real unit="N.m"/></ssd:Connector>
          <ssd:Connector name="phi[1]" kind="output"><ssc:Real unit="rad"/></ssd:Connector>
          <ssd:Connector name="phi[2]" kind="output"><ssc:Real unit="rad"/></ssd:Connector>
          <ssd:Connector name="dphi[1]" kind="output"><ssc:Real unit="rad/s"/></ssd:Connector>
          <ssd:Connector name="dphi[2]" kind="output"><ssc:Real unit="rad/s"/></ssd:Connector>
          <ssd:Connector name="ddphi_lag[1]" kind="output"><ssc:Real unit="rad/s2"/></ssd:Connector>
          <ssd:Connector name="ddphi_lag[2]" kind="output"><ssc:Real unit="rad/s2"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/plant.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="trajectory" type="application/x-fmu-sharedlibrary" source="resources/ellipse.fmu">
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
                  version="1.0" name="ellipse">
                <ssv:Parameters>
                  <ssv:Parameter name="elbow"><ssv:Integer value="1"/></ssv:Parameter>
                  <ssv:Parameter name="omega"><ssv:Real value="0.5" unit="rad/s"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="controller" source="resources/controller.fmu">
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/controller.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
{connections}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="{stop}"/>
</ssd:SystemStructureDescription>
"""
HAND_PLANT_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="plant">
  <ssv:Parameters>
    <ssv:Parameter name="phi0[1]"><ssv:Real value="-0.13744787850815865" unit="rad"/></ssv:Parameter>
    <ssv:Parameter name="phi0[2]"><ssv:Real value="1.8456920838112136" unit="rad"/></ssv:Parameter>
    <ssv:Parameter name="dphi0[1]"><ssv:Real value="0.09526911934581185" unit="rad/s"/></ssv:Parameter>
    <ssv:Parameter name="m_b"><ssv:Real value="2" unit="kg"/></ssv:Parameter>
    <ssv:Parameter name="n_substeps"><ssv:Integer value="1"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""
HAND_CONTROLLER_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="c">
  <ssv:Parameters>
    <ssv:Parameter name="estimate[1]"><ssv:Boolean value="true"/></ssv:Parameter>
    <ssv:Parameter name="p_hat0[1]"><ssv:Real value="3.0" unit="kg"/></ssv:Parameter>
    <ssv:Parameter name="gamma0[2]"><ssv:Real value="180"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""
HAND_LINKS = [("plant", "phi", "controller", "phi"), ("plant", "dphi", "controller", "dphi"),
              ("plant", "ddphi_lag", "controller", "ddphi"), ("trajectory", "phi_d", "controller", "phi_d"),
              ("trajectory", "dphi_d", "controller", "dphi_d"), ("trajectory", "ddphi_d", "controller", "ddphi_d"),
              ("controller", "tau", "plant", "tau")]


def _hand_written(fmu_dir: Path, path: Path, *, extra_connection: str = "", plant_ssv: str = HAND_PLANT_SSV) -> Path:
    conns = "\n".join(
        f'      <ssd:Connection startElement="{a}" startConnector="{av}[{j}]" endElement="{b}" endConnector="{bv}[{j}]"/>'
        for a, av, b, bv in HAND_LINKS for j in (1, 2)) + extra_connection
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", HAND_SSD.format(connections=conns, stop=STOP))
        z.writestr("resources/plant.ssv", plant_ssv)
        z.writestr("resources/controller.ssv", HAND_CONTROLLER_SSV)
        for name, fmu in (("arm", "TwoLinkArm"), ("ellipse", "EllipseTrajectory"),
                          ("controller", "AdaptiveComputedTorque")):
            z.write(fmu_dir / f"{fmu}.fmu", f"resources/{name}.fmu")
    return path


def test_hand_written_ssp_is_valid_ssp(fmu_dir, tmp_path):
    read_ssd(str(_hand_written(fmu_dir, tmp_path / "hand.ssp")), validate=True)


def test_hand_written_ssp_loads(fmu_dir, tmp_path):
    data = load_ssp(_hand_written(fmu_dir, tmp_path / "hand.ssp"))
    assert data["components"]["plant"]["source"] == "resources/arm.fmu"
    assert data["components"]["plant"]["parameters"]["n_substeps"] == (1, None)
    assert data["components"]["controller"]["parameters"]["estimate[1]"] == (True, None)
    assert data["experiment"] == {"start": 0.0, "stop": STOP}
    assert ("plant.ddphi_lag[2]", "controller.ddphi[2]") in data["connections"]


@pytest.mark.integration
def test_hand_written_ssp_runs_like_the_scenario(fmu_dir, lag_run, tmp_path):
    doc, dirs = scenario_document_from_ssp(_hand_written(fmu_dir, tmp_path / "hand.ssp"),
                                           extract_to=tmp_path / "x")
    assert doc["experiment"]["step"] == 0.001        # from the FMUs' DefaultExperiment
    toml = tmp_path / "hand.toml"
    toml.write_text(toml_dumps(doc))
    run = armcosim.run_scenario(toml, fmu_path=[dirs], progress=False)
    for n in hostlib.ESTIMATES + ("plant.phi[1]", "controller.tau[2]"):
        assert np.array_equal(run.data[n], lag_run.data[n]), n


def test_unsupported_ssp_features_are_all_reported(fmu_dir, tmp_path):
    bad = ('\n      <ssd:Connection startElement="plant" startConnector="tip_y" endElement="controller" '
           'endConnector="p_true[1]"><ssc:LinearTransformation factor="2"/></ssd:Connection>'
           '\n      <ssd:Connection startConnector="u" endElement="plant" endConnector="tau[1]"/>')
    path = _hand_written(fmu_dir, tmp_path / "bad.ssp", extra_connection=bad)
    with pytest.raises(ScenarioError) as err:
        load_ssp(path)
    text = str(err.value)
    assert "transformations (LinearTransformation) are not supported" in text
    assert "system's own connectors are not supported" in text
    assert len(err.value.problems) == 2


def test_unit_mismatch_is_an_error(fmu_dir, tmp_path):
    path = _hand_written(fmu_dir, tmp_path / "units.ssp",
                         plant_ssv=HAND_PLANT_SSV.replace('value="2" unit="kg"', 'value="2000" unit="g"'))
    with pytest.raises(ScenarioError, match="parameter m_b in 'g', but the FMU's unit is 'kg'"):
        scenario_document_from_ssp(path, extract_to=tmp_path / "u")


def test_export_rejects_events(fmu_dir, tmp_path):
    text = LAG.read_text() + '\n[[events]]\ntime = 0.5\nset = { "plant.m_b" = 3.0 }\n'
    scenario = tmp_path / "with_event.toml"
    scenario.write_text(text)
    assert armcosim.master.check_scenario(scenario, fmu_path=[fmu_dir]).events     # a valid scenario
    with pytest.raises(ScenarioError, match="SSP 1.0 has no timed events"):
        export_ssp(scenario, tmp_path / "x.ssp", fmu_path=[fmu_dir])


def test_export_ssp_command(fmu_dir, tmp_path, capsys):
    import argparse
    from armcosim.cli import export_ssp as ssp
    ap = argparse.ArgumentParser(prog="armcosim")
    ssp.add_parser(ap.add_subparsers(dest="command"))
    args = ap.parse_args(["export-ssp", str(LAG), "-o", str(tmp_path / "c.ssp"), "--fmu-path", str(fmu_dir)])
    assert args.func(args) == 0 and "wrote" in capsys.readouterr().out
    read_ssd(str(tmp_path / "c.ssp"))
    args = ap.parse_args(["export-ssp", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "d.ssp")])
    assert args.func(args) == 2 and "missing.toml" in capsys.readouterr().err


# --- every value form and type through SSP (the scenario file and the SSP standard are the oracles)

def _flat_parameters(text: str) -> dict[tuple[str, str], object]:
    """(component, variable) -> value of a scenario's [components.*.parameters], vectors by element."""
    out = {}
    for comp, spec in tomllib.loads(text)["components"].items():
        for name, value in spec.get("parameters", {}).items():
            if isinstance(value, list):
                out.update({(comp, f"{name}[{i}]"): v for i, v in enumerate(value, start=1)})
            else:
                out[(comp, name)] = value
    return out


@pytest.mark.parametrize("ssv", [False, True])
def test_export_carries_every_parameter_with_its_type(fmu_dir, tmp_path, ssv):
    """Every parameter the scenario sets, of every type, comes back from the exported SSP with
    its value and type (Integer as int, Boolean as bool); values unlike the FMUs' defaults
    (n_substeps = 3, elbow = -1, estimate[3] = true) so a dropped one cannot pass as the default."""
    text = (LAG.read_text().replace("n_substeps = 1", "n_substeps = 3").replace("elbow = 1", "elbow = -1")
            .replace('"estimate[2]" = true ', '"estimate[2]" = true\n"estimate[3]" = true\n"p_hat0[3]" = 0.5\n'
                     '"p_high[3]" = 2.0\n"gamma0[3]" = 20.0 '))
    scenario = tmp_path / "typed.toml"
    scenario.write_text(text)
    path = export_ssp(scenario, tmp_path / "typed.ssp", fmu_path=[fmu_dir], ssv=ssv)
    data = load_ssp(path)
    expected = _flat_parameters(text)
    assert {type(v) for v in expected.values()} == {float, int, bool}
    got = {(c, n): v for c, comp in data["components"].items() for n, (v, _) in comp["parameters"].items()}
    missing = sorted(set(expected) - set(got))
    assert not missing, f"parameters lost in the export: {missing}"
    for key, value in expected.items():
        want = float(value) if isinstance(value, float) else value
        assert got[key] == want and type(got[key]) is type(want), (key, got[key], value)


@pytest.mark.parametrize("form, value", [("true", True), ("1", True), ("false", False), ("0", False)])
def test_import_reads_every_boolean_form_the_standard_allows(fmu_dir, tmp_path, form, value):
    """xs:boolean (the type of ssv:Boolean/@value) is one of true, false, 1, 0 (XML Schema part 2,
    3.2.2); each is read as what it means, whatever the FMU's default."""
    controller = HAND_CONTROLLER_SSV.replace('<ssv:Boolean value="true"/>', f'<ssv:Boolean value="{form}"/>')
    assert f'<ssv:Boolean value="{form}"/>' in controller
    path = _hand_written_with(fmu_dir, tmp_path / "bool.ssp", controller_ssv=controller)
    data = load_ssp(path)
    assert data["components"]["controller"]["parameters"]["estimate[1]"] == (value, None)
    assert type(data["components"]["controller"]["parameters"]["estimate[1]"][0]) is bool


@pytest.mark.parametrize("form", ["yes", "True", "2", ""])
def test_import_refuses_a_boolean_the_standard_does_not_allow(fmu_dir, tmp_path, form):
    controller = HAND_CONTROLLER_SSV.replace('<ssv:Boolean value="true"/>', f'<ssv:Boolean value="{form}"/>')
    path = _hand_written_with(fmu_dir, tmp_path / "bad.ssp", controller_ssv=controller)
    with pytest.raises(ScenarioError, match=f"expected a Boolean value, got '{form}'"):
        load_ssp(path)


def _hand_written_with(fmu_dir: Path, path: Path, *, controller_ssv: str = HAND_CONTROLLER_SSV,
                       steps: dict[str, str] | None = None) -> Path:
    """The hand-written SSP with another controller SSV and/or FMUs whose DefaultExperiment
    stepSize is changed (``{"arm": "0.004", ...}``, by the names in the SSP's resources/)."""
    conns = "\n".join(
        f'      <ssd:Connection startElement="{a}" startConnector="{av}[{j}]" endElement="{b}" endConnector="{bv}[{j}]"/>'
        for a, av, b, bv in HAND_LINKS for j in (1, 2))
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", HAND_SSD.format(connections=conns, stop=STOP))
        z.writestr("resources/plant.ssv", HAND_PLANT_SSV)
        z.writestr("resources/controller.ssv", controller_ssv)
        for name, fmu in (("arm", "TwoLinkArm"), ("ellipse", "EllipseTrajectory"),
                          ("controller", "AdaptiveComputedTorque")):
            data = (fmu_dir / f"{fmu}.fmu").read_bytes()
            if steps and name in steps:
                data = _with_step_size(data, steps[name])
            z.writestr(f"resources/{name}.fmu", data)
    return path


def _with_step_size(fmu: bytes, step: str) -> bytes:
    """The FMU archive with its DefaultExperiment/@stepSize replaced."""
    import io
    src, out = zipfile.ZipFile(io.BytesIO(fmu)), io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                assert text.count('stepSize="0.001"') == 1
                data = text.replace('stepSize="0.001"', f'stepSize="{step}"').encode()
            dst.writestr(info, data)
    return out.getvalue()


@pytest.mark.parametrize("steps, expected", [({"arm": "0.004", "controller": "0.0005"}, 0.0005),
                                             ({"ellipse": "0.002"}, 0.001),
                                             ({"arm": "0.01", "ellipse": "0.002", "controller": "0.004"}, 0.002)])
def test_import_takes_the_smallest_default_step_of_the_fmus(fmu_dir, tmp_path, steps, expected):
    """Without the armcosim annotation, the step is the smallest DefaultExperiment stepSize of
    the FMUs (the one every FMU accepts as fine enough; oracle: min of the values written)."""
    path = _hand_written_with(fmu_dir, tmp_path / "steps.ssp", steps=steps)
    doc, _ = scenario_document_from_ssp(path, extract_to=tmp_path / "x")
    assert doc["experiment"]["step"] == expected


def test_fmpy_simulate_ssp_runs_the_default_export_with_our_parameters(tmp_path):
    """fmpy's simulate_ssp (issue 27) applies only the parameter set it is given: the export carries every
    parameter once more in resources/parameters.system.ssv for it. Its loop is sampled Jacobi with every
    connector 0 before the first step, so the system is one whose outputs start at 0 (CSource offset 0 ->
    CGain -> CIntegrator): our jacobi-sampled, one row later (fmpy labels a row with the step's start),
    agrees to 1e-12 (fmpy accumulates time, t += h). Without the parameters (slope 2, k 3, x0 0.5 instead of
    the FMUs' defaults) it would not. CGain's input bypass is connected to nothing: the export leaves it out,
    since fmpy 0.3.32 wires such a connector to the last connection's source (src.y: bypass became true)."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv
    from armcosim.master.ssp_export import FMPY_PARAMETERS
    from testfmus import build_c_fmu, gcc_available
    from testfmus.scenarios import scenario
    if not gcc_available():
        pytest.skip("gcc is needed to build the C test FMUs")
    for kind in ("source", "gain", "integrator"):
        build_c_fmu(kind, tmp_path)
    path = tmp_path / "chain.toml"
    path.write_text(scenario(stop=1.0, step=0.01, algorithm="jacobi-sampled",
                             components={"src": ("CSource.fmu", "offset = 0.0, slope = 2.0"),
                                         "g": ("CGain.fmu", "k = 3.0"), "i": ("CIntegrator.fmu", "x0 = 0.5")},
                             connections=[("src.y", "g.u"), ("g.y", "i.u")]))
    ours = armcosim.run_scenario(path, progress=False)
    ssp = export_ssp(path, tmp_path / "chain.ssp")
    fm = simulate_ssp(str(ssp), stop_time=1.0, step_size=0.01, parameter_set=read_ssv(str(ssp), FMPY_PARAMETERS))
    assert len(fm) == 100 and fm["i.y"][-1] > 1.0
    np.testing.assert_allclose(fm["i.y"], ours["i.y"][1:], rtol=1e-12, atol=0)
    np.testing.assert_allclose(fm["g.y"], ours["g.y"][1:], rtol=1e-12, atol=0)
    bare = simulate_ssp(str(ssp), stop_time=1.0, step_size=0.01)        # what fmpy does with our SSP alone
    assert not np.allclose(bare["i.y"], fm["i.y"])
