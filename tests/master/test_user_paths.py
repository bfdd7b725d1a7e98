"""Every user path and input: one line naming it and the reason, never a traceback (issue 15 items 6, 7)."""
from __future__ import annotations

import zipfile

import pytest

from armcosim.cli import main
from testfmus.scenarios import source_into

pytestmark = [pytest.mark.fmu]

CHAIN = source_into()


def _one_error(capsys, *words):
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    for w in words:
        assert w in err, err
    return err


def test_fmu_path_that_does_not_exist_is_an_error(fmu_dir, write_scenario, capsys):
    path = write_scenario(CHAIN)
    assert main(["validate", str(path), "--fmu-path", "/nonexistent"]) == 2
    _one_error(capsys, "--fmu-path: /nonexistent: no such folder; expected a folder to search for FMUs")
    assert main(["validate", str(path), "--fmu-path", str(path)]) == 2
    _one_error(capsys, f"--fmu-path: {path}: is not a folder")


def test_a_utf8_bom_is_accepted(fmu_dir, write_scenario, capsys):
    """A BOM gave "Invalid statement (line 1, column 1)"."""
    path = write_scenario(CHAIN)
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert main(["validate", str(path)]) == 0


def test_inspect_bad_files_one_problem_each(fmu_dir, tmp_path, capsys):
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    toml = tmp_path / "s.toml"
    toml.write_text(CHAIN)
    cut = tmp_path / "cut.fmu"
    cut.write_bytes((fmu_dir / "CGain.fmu").read_bytes()[:3000])
    v3 = tmp_path / "v3.fmu"                         # FMI 2.0 XML that says fmiVersion="3.0"
    me = tmp_path / "me.fmu"                         # model exchange only
    with zipfile.ZipFile(fmu_dir / "CGain.fmu") as zi, zipfile.ZipFile(v3, "w") as z3, \
            zipfile.ZipFile(me, "w") as zm:
        for it in zi.infolist():
            data = zi.read(it.filename)
            if it.filename == "modelDescription.xml":
                z3.writestr(it.filename, data.replace(b'fmiVersion="2.0"', b'fmiVersion="3.0"'))
                xml = data.decode()
                start = xml.index("<CoSimulation")
                end = xml.index(">", xml.index("</CoSimulation>") if "</CoSimulation>" in xml else start) + 1
                zm.writestr(it.filename, (xml[:start] + '<ModelExchange modelIdentifier="CGain"/>' + xml[end:]).encode())
            else:
                z3.writestr(it.filename, data)
                zm.writestr(it.filename, data)
    for f in (text, toml, cut):
        assert main(["inspect", str(f)]) == 2
        _one_error(capsys, str(f), "not a readable zip archive")
    assert main(["inspect", str(v3)]) == 2
    _one_error(capsys, 'it declares fmiVersion="3.0" but its variables are FMI 2.0 <ScalarVariable> elements')
    # a model-exchange-only FMU is inspected (issue 14: the master integrates such FMUs)
    assert main(["inspect", str(me)]) == 0
    assert "FMI 2.0, offers model-exchange" in capsys.readouterr().out


def test_export_ssp_output_paths(fmu_dir, write_scenario, tmp_path, capsys):
    path = write_scenario(CHAIN)
    assert main(["export-ssp", str(path), "-o", str(tmp_path / "missing" / "x.ssp")]) == 2
    _one_error(capsys, "x.ssp: cannot write the file: no such folder")
    assert main(["export-ssp", str(path), "-o", str(tmp_path)]) == 2
    _one_error(capsys, f"{tmp_path}: is a folder; -o expects the .ssp file to write")
    assert main(["export-ssp", str(path), "-o", str(tmp_path / "ok.ssp")]) == 0
    assert zipfile.is_zipfile(tmp_path / "ok.ssp")


def test_sweep_out_an_existing_file(fmu_dir, write_scenario, tmp_path, capsys):
    path = write_scenario(CHAIN)
    f = tmp_path / "table.csv"
    f.write_text("x")
    assert main(["sweep", str(path), "--vary", "src.slope=[1,2]", "--out", str(f), "--workers", "0",
                 "--no-progress"]) == 2
    err = _one_error(capsys, f"{f}: is a file; --out expects a folder")
    assert err.count("\n") == 1 and f.read_text() == "x"


def test_analyze_names_the_option_for_a_gain_too_large(capsys):
    with pytest.raises(SystemExit) as ex:
        main(["analyze", "gains", "--kp", "1e300", "--kv", "30", "--no-solvers"])
    assert ex.value.code == 2
    _one_error(capsys, "argument --kp: expected gains of magnitude <= 1e+10")
