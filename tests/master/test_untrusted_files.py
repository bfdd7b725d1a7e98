"""Untrusted files and output folders (issue 18): regular files only where a file is expected,
results and plots written only inside the output folder, never through a planted symlink.

The oracle is the filesystem: the file a planted symlink points at keeps its content (or
is never created), and nothing appears outside the output folder.
"""
from __future__ import annotations

import os
import threading
import zipfile
from pathlib import Path

import pytest

from armcosim import cli
from armcosim.safeio import FileRefused, read_regular, safe_filename
from testfmus.scenarios import source_into

SCENARIO = source_into("g", "CGain.fmu", stop=0.1, step=0.05)


def run_cli(argv, capsys) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _errors(err: str) -> list[str]:
    """The lines of stderr that are not warnings (the scenario's unfed input is warned about, issue 24)."""
    return [line for line in err.strip().splitlines() if ": warning: " not in line]


@pytest.fixture
def scenario(tmp_path, fmu_dir) -> Path:
    work = tmp_path / "work"
    work.mkdir()
    for n in ("CSource.fmu", "CGain.fmu"):
        (work / n).write_bytes((fmu_dir / n).read_bytes())
    (work / "s.toml").write_text(SCENARIO)
    (tmp_path / "escape").mkdir()
    return work / "s.toml"


# ------------------------------------------------------------------------------ unit


@pytest.mark.unit
@pytest.mark.parametrize("text, name", [("/tmp/x.y", "tmp_x.y"), ("..", "_"), ("../../etc/passwd", "etc_passwd"),
                                        ("plant", "plant"), ("a\\b:c", "a_b_c"), ("", "_"), (".hidden", "_hidden"),
                                        ("phi[1]", "phi[1]")])
def test_safe_filename(text, name):
    assert safe_filename(text) == name
    assert "/" not in safe_filename(text) and not safe_filename(text).startswith(".")


@pytest.mark.unit
def test_read_regular_refuses_devices_fifos_and_folders(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, kind in ((Path("/dev/zero"), "a character device"), (fifo, "a FIFO"), (tmp_path, "a folder")):
        with pytest.raises(FileRefused, match=f"is {kind}; expected a regular file"):
            read_regular(path, "scenario file")
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    with pytest.raises(FileRefused, match="a character device"):
        read_regular(link, "scenario file")
    big = tmp_path / "big"
    big.write_bytes(b"x" * 2000)
    with pytest.raises(FileRefused, match="2000 bytes, more than the limit of 1000"):
        read_regular(big, max_bytes=1000)
    assert read_regular(big, max_bytes=2000) == b"x" * 2000


# ------------------------------------------------------------------------ commands


@pytest.mark.integration
def test_scenario_that_is_a_device_is_refused(tmp_path, capsys):
    link = tmp_path / "zero.toml"
    link.symlink_to("/dev/zero")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for path in (link, fifo, tmp_path):
        code, _, err = run_cli(["validate", path], capsys)
        assert code == 2 and "regular file" in err and "Traceback" not in err, err
        assert len(err.strip().splitlines()) <= 2, err
    code, _, err = run_cli(["validate", tmp_path / "zero.ssp"], capsys)      # missing
    assert code == 2


@pytest.mark.integration
@pytest.mark.parametrize("planted", ["results.csv", "run.json"])
def test_run_does_not_follow_a_planted_symlink(planted, scenario, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "escape" / "victim"
    victim.write_text("precious\n")
    (out / planted).symlink_to(victim)
    code, _, err = run_cli(["run", scenario, "--out", out, "--no-progress", "--quiet"], capsys)
    assert code == 2 and "Traceback" not in err and len(_errors(err)) == 1, err   # kept, not followed
    assert victim.read_text() == "precious\n"
    code, _, err = run_cli(["run", scenario, "--out", out, "--no-progress", "--quiet", "--overwrite"], capsys)
    assert code == 0, err
    assert victim.read_text() == "precious\n"                     # the link was replaced, not followed
    assert not (out / planted).is_symlink() and (out / planted).is_file()
    assert sorted(p.name for p in (tmp_path / "escape").iterdir()) == ["victim"]


@pytest.mark.integration
def test_plot_stays_in_the_run_folder(scenario, tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = run_cli(["run", scenario, "--out", out, "--no-progress", "--quiet"], capsys)
    assert code == 0, err
    # a results.csv whose column names are paths
    evil = str(tmp_path / "escape" / "evil")
    (out / "results.csv").write_text(f'"time","{evil}.y","../../up.y"\n0,1,2\n0.1,2,3\n')
    code, stdout, err = run_cli(["plot", out], capsys)
    assert code == 0, err
    made = [Path(line) for line in stdout.split()]
    assert made and all(p.parent == out / "plots" for p in made), made
    # one figure per component (the text before the first dot), its name made plain
    assert {p.name for p in made} == {safe_filename(c.split(".", 1)[0], suffix=".png")
                                      for c in (f"{evil}.y", "../../up.y")}
    assert sorted(p.name for p in (tmp_path / "escape").iterdir()) == []
    assert not (tmp_path / "up.png").exists() and not (tmp_path.parent / "up.png").exists()


@pytest.mark.integration
def test_plot_does_not_follow_a_plots_symlink(scenario, tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli(["run", scenario, "--out", out, "--no-progress", "--quiet"], capsys)[0] == 0
    (out / "plots").symlink_to(tmp_path / "escape")
    code, _, err = run_cli(["plot", out], capsys)
    assert code != 0 and "plots: is a symbolic link, not a folder armcosim made" in err and "Traceback" not in err, err
    assert list((tmp_path / "escape").iterdir()) == []


@pytest.mark.integration
def test_plot_refuses_a_device_named_in_run_json(scenario, tmp_path, capsys):
    """run.json's scenario path leads to a FIFO: reading the true payload curves neither hangs
    nor reads it (a FIFO without a writer would block an ordinary open forever); a
    results.csv that is a link to /dev/zero is refused."""
    import json
    from armcosim.papers.fotouhi1999 import figures
    out = tmp_path / "out"
    assert run_cli(["run", scenario, "--out", out, "--no-progress", "--quiet"], capsys)[0] == 0
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    meta = json.loads((out / "run.json").read_text())
    assert isinstance(meta["scenario"], dict) and "path" in meta["scenario"]
    meta["scenario"]["path"] = str(fifo)
    (out / "run.json").write_text(json.dumps(meta))
    done = {}

    def read():
        try:
            done["r"] = figures._true_value_curves(out, [])
        except BaseException as e:  # noqa: BLE001 - reported below
            done["r"] = e
    t = threading.Thread(target=read, daemon=True)
    t.start()
    t.join(30)
    assert "r" in done, "reading the scenario named in run.json hung on a FIFO"
    assert done["r"] == {}, done["r"]
    (out / "results.csv").unlink()
    (out / "results.csv").symlink_to("/dev/zero")
    code, _, err = run_cli(["plot", out], capsys)
    assert code != 0 and "not a regular file" in err and "Traceback" not in err, err


@pytest.mark.integration
def test_resources_beside_the_ssp_do_not_replace_the_archive_fmu(scenario, tmp_path, fmu_dir, capsys):
    """An SSP's FMUs come from the archive only, whatever lies beside it."""
    from armcosim.master.ssp_export import export_ssp
    ssp = export_ssp(scenario, tmp_path / "work" / "s.ssp")
    res = tmp_path / "work" / "resources"
    res.mkdir()
    # a different (and broken) file with the same names beside the .ssp
    for n in ("CSource.fmu", "CGain.fmu"):
        (res / n).write_bytes(b"not an fmu")
    code, _, err = run_cli(["run", ssp, "--out", tmp_path / "o", "--no-progress", "--quiet"], capsys)
    assert code == 0, err
    with zipfile.ZipFile(ssp) as z:
        assert z.read("resources/CGain.fmu") == (fmu_dir / "CGain.fmu").read_bytes()
    import armcosim
    sc = armcosim.scenario.load_scenario(ssp)
    for c in sc.components:
        assert res not in c.fmu_path.parents and c.fmu_path.read_bytes()[:2] == b"PK"


@pytest.mark.integration
def test_a_sweep_over_an_ssp_extracts_it_once(scenario, tmp_path, monkeypatch, capsys):
    import tempfile
    from armcosim.master.ssp_export import export_ssp
    ssp = export_ssp(scenario, tmp_path / "work" / "s.ssp")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    code, _, err = run_cli(["sweep", ssp, "--vary", "g.k=1:4:1", "--workers", "0", "--out", tmp_path / "sw",
                            "--no-progress"], capsys)
    assert code == 0, err
    assert len(list(tmp.glob("armcosim-ssp-*"))) == 1
    rows = (tmp_path / "sw" / "sweep.csv").read_text().splitlines()
    assert len(rows) == 5



@pytest.mark.integration
def test_sweep_does_not_follow_a_planted_runs_symlink(scenario, tmp_path, capsys):
    out = tmp_path / "sw"
    out.mkdir()
    (out / "runs").symlink_to(tmp_path / "escape")
    code, _, err = run_cli(["sweep", scenario, "--vary", "g.k=1:2:1", "--workers", "0", "--out", out,
                            "--per-run-csv", "--no-progress"], capsys)
    assert code == 2 and "runs: is a symbolic link, not a folder armcosim made" in err, err
    assert "Traceback" not in err and len(_errors(err)) == 1, err
    assert list((tmp_path / "escape").iterdir()) == []


@pytest.mark.integration
@pytest.mark.parametrize("header, word", [
    ('"time","src.y","src.steps","src.odd","src.y"', "names column 'src.y' twice (columns 2 and 5)"),
    ('"time","src.y","src.steps","src.odd",""', "column 5 of the header has no name"),
    ('"tim","src.y","src.steps","src.odd","g.y"', "the first column is 'tim', expected 'time'"),
])
def test_plot_refuses_a_damaged_header_in_one_line(header, word, scenario, tmp_path, capsys):
    """Issue 26: a duplicate column was a numpy ValueError traceback."""
    out = tmp_path / "out"
    assert run_cli(["run", scenario, "--out", out, "--no-progress", "--quiet"], capsys)[0] == 0
    csv = out / "results.csv"
    lines = csv.read_text().splitlines()
    csv.write_text("\n".join([header, *lines[1:]]) + "\n")
    code, _, err = run_cli(["plot", out], capsys)
    assert code == 2 and word in err and "Traceback" not in err and len(_errors(err)) == 1, err


@pytest.mark.integration
def test_plot_draws_a_column_without_a_dot(scenario, tmp_path, capsys):
    """Issue 26: a column name without a '.' (not instance.variable) was an IndexError traceback;
    it is drawn in a figure of its own name."""
    out = tmp_path / "out"
    assert run_cli(["run", scenario, "--out", out, "--no-progress", "--quiet"], capsys)[0] == 0
    csv = out / "results.csv"
    text = csv.read_text()
    csv.write_text(text.replace('"g.y"', '"gy"', 1))
    meta = (out / "run.json").read_text()
    (out / "run.json").write_text(meta.replace('"g.y"', '"gy"'))
    code, stdout, err = run_cli(["plot", out], capsys)
    assert code == 0 and "Traceback" not in err, err
    assert (out / "plots" / "gy.png").is_file() and (out / "plots" / "src.png").is_file(), stdout
