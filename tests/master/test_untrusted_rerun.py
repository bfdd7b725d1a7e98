"""A rerun loads only what it checked in the same read (issue 26).

Each crafted ``run.json`` (or planted file) is made here. The oracles are the filesystem
and the original run: a rerun that works gives the original's ``results.csv`` byte for
byte (determinism), and a planted file that would change the numbers is never used.
"""
from __future__ import annotations

import json
import os
import shutil
import threading
import zipfile
from pathlib import Path

import pytest

from armcosim import cli
from testfmus.scenarios import source_into

SCENARIO = source_into("g", "CGain.fmu", stop=0.1, step=0.05)


def run_cli(argv, capsys) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


@pytest.fixture
def scenario(tmp_path, fmu_dir) -> Path:
    work = tmp_path / "work"
    work.mkdir()
    for n in ("CSource.fmu", "CGain.fmu"):
        shutil.copyfile(fmu_dir / n, work / n)
    (work / "s.toml").write_text(SCENARIO)
    return work / "s.toml"


@pytest.fixture
def ssp_run(scenario, tmp_path, capsys) -> tuple[Path, Path]:
    """An SSP exported from the scenario, run once: (the .ssp, the run folder)."""
    from armcosim.master.ssp_export import export_ssp
    ssp = export_ssp(scenario, tmp_path / "work" / "s.ssp")
    out = tmp_path / "first"
    code, _, err = run_cli(["run", ssp, "--out", out, "--no-progress", "--quiet"], capsys)
    assert code == 0, err
    return ssp, out


def _edit(run_json: Path, change) -> None:
    meta = json.loads(run_json.read_text())
    change(meta)
    run_json.write_text(json.dumps(meta))


def _in_thread(fn, timeout=60):
    done = {}

    def go():
        try:
            done["r"] = fn()
        except BaseException as e:  # noqa: BLE001 - returned to the test
            done["r"] = e
    t = threading.Thread(target=go, daemon=True)
    t.start()
    t.join(timeout)
    assert "r" in done, "hung"
    return done["r"]


# ------------------------------------------------------------------------ the SSP rerun (High)


@pytest.mark.integration
def test_rerun_of_an_ssp_run_works_and_is_bit_identical(ssp_run, tmp_path, capsys):
    """Before: the run.json named FMUs in the run's extraction folder, gone after the run, so
    every rerun of an SSP run failed with 'no longer exists'."""
    ssp, first = ssp_run
    meta = json.loads((first / "run.json").read_text())
    rec = meta["rerun"]["ssp"]
    assert rec["path"] == str(ssp.resolve()) and rec["members"] == {"src": "resources/CSource.fmu",
                                                                     "g": "resources/CGain.fmu"}
    code, _, err = run_cli(["run", first / "run.json", "--out", tmp_path / "again", "--no-progress", "--quiet"],
                           capsys)
    assert code == 0, err
    assert (tmp_path / "again" / "results.csv").read_bytes() == (first / "results.csv").read_bytes()
    # and the rerun's own run.json reruns too (the SSP record carried forward)
    code, _, err = run_cli(["run", tmp_path / "again" / "run.json", "--out", tmp_path / "third", "--no-progress",
                            "--quiet"], capsys)
    assert code == 0, err
    assert (tmp_path / "third" / "results.csv").read_bytes() == (first / "results.csv").read_bytes()


@pytest.mark.integration
def test_rerun_of_an_ssp_run_never_loads_a_file_planted_at_the_recorded_path(ssp_run, tmp_path, fmu_dir, capsys):
    """Another user recreates the recorded extraction path with an FMU of theirs (here: CGain
    replaced by CSource, which would change every number): the rerun re-extracts the SSP
    into a private folder of its own and never opens the planted file."""
    ssp, first = ssp_run
    meta = json.loads((first / "run.json").read_text())
    planted = Path(meta["components"]["g"]["fmu"])
    assert planted.parent.parent.name.startswith("armcosim-ssp-")
    shutil.rmtree(planted.parent.parent)          # gone when the run's process ended
    planted.parent.mkdir(parents=True)
    shutil.copyfile(fmu_dir / "CSource.fmu", planted)
    code, _, err = run_cli(["run", first / "run.json", "--out", tmp_path / "again", "--no-progress", "--quiet"],
                           capsys)
    assert code == 0, err
    assert (tmp_path / "again" / "results.csv").read_bytes() == (first / "results.csv").read_bytes()
    again = json.loads((tmp_path / "again" / "run.json").read_text())
    assert Path(again["components"]["g"]["fmu"]) != planted
    shutil.rmtree(planted.parent.parent, ignore_errors=True)


@pytest.mark.integration
def test_rerun_refuses_a_changed_ssp(ssp_run, tmp_path, capsys):
    ssp, first = ssp_run
    with zipfile.ZipFile(ssp, "a") as z:
        z.writestr("extra.txt", "changed")
    code, _, err = run_cli(["run", first / "run.json", "--out", tmp_path / "again", "--no-progress", "--quiet"],
                           capsys)
    assert code == 2 and "has changed since the run" in err and "Traceback" not in err, err


@pytest.mark.integration
def test_an_fmu_swapped_after_the_check_is_refused_not_loaded(scenario, fmu_dir):
    """The master hashes the very bytes it extracts: an FMU replaced between resolve() (which
    hashed it) and instantiation is refused."""
    import armcosim
    from armcosim.archive import ArchiveError
    from armcosim.master import Execution, resolve
    with zipfile.ZipFile(scenario.parent / "CGain.fmu", "a") as z:
        z.comment = str(scenario).encode()        # a hash of its own: not extracted by an earlier test
    system = resolve(armcosim.scenario.load_scenario(scenario))
    shutil.copyfile(fmu_dir / "CSource.fmu", scenario.parent / "CGain.fmu")   # same name, other FMU
    with pytest.raises(ArchiveError, match="changed after it was checked"):
        with Execution(system) as ex:
            ex.run()


# ---------------------------------------------------------------------- scenario-file reruns


@pytest.fixture
def toml_run(scenario, tmp_path, capsys) -> Path:
    out = tmp_path / "first"
    code, _, err = run_cli(["run", scenario, "--out", out, "--no-progress", "--quiet"], capsys)
    assert code == 0, err
    return out / "run.json"


@pytest.mark.integration
@pytest.mark.skipif(os.name != "posix", reason="file modes")
def test_rerun_refuses_fmus_in_a_folder_others_can_write_to(toml_run, scenario, tmp_path, capsys):
    os.chmod(scenario.parent, 0o777)
    try:
        code, _, err = run_cli(["run", toml_run, "--out", tmp_path / "again", "--no-progress", "--quiet"], capsys)
    finally:
        os.chmod(scenario.parent, 0o755)
    assert code == 2 and "another user could replace it" in err and "mode 777" in err, err
    code, _, err = run_cli(["run", toml_run, "--out", tmp_path / "again", "--no-progress", "--quiet"], capsys)
    assert code == 0, err


@pytest.mark.integration
def test_rerun_with_no_components_recorded_pins_nothing_and_is_refused(toml_run, tmp_path, capsys):
    """Before: with 'components' empty the rerun ran whatever FMUs the scenario text found
    beside the scenario_path the run.json chose, and 'checked by hash' covered nothing."""
    _edit(toml_run, lambda m: m.update(components={}))
    code, _, err = run_cli(["run", toml_run, "--out", tmp_path / "again", "--no-progress", "--quiet"], capsys)
    assert code == 2 and "records no FMU for it" in err and "Traceback" not in err, err
    assert not (tmp_path / "again").exists()


@pytest.mark.integration
def test_rerun_refuses_a_relative_or_unhashed_fmu(toml_run, tmp_path, capsys):
    _edit(toml_run, lambda m: m["components"]["g"].update(fmu="CGain.fmu", sha256=None))
    code, _, err = run_cli(["run", toml_run, "--out", tmp_path / "again", "--no-progress", "--quiet"], capsys)
    assert code == 2 and "expected an absolute 'fmu' path and its 'sha256'" in err, err


@pytest.mark.integration
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="FIFOs")
def test_rerun_of_a_fifo_or_dev_zero_neither_hangs_nor_reads_it(toml_run, tmp_path, capsys):
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    code = _in_thread(lambda: cli.main(["run", str(fifo), "--out", str(tmp_path / "a"), "--no-progress"]))
    err = capsys.readouterr().err
    assert code == 2 and "a FIFO; expected a regular file" in err, err
    zero = tmp_path / "zero.json"
    zero.symlink_to("/dev/zero")
    code = _in_thread(lambda: cli.main(["run", str(zero), "--out", str(tmp_path / "b"), "--no-progress"]))
    err = capsys.readouterr().err
    assert code == 2 and "a character device" in err, err
    # the scenario path a run.json names (compared to say "changed since") is a FIFO
    _edit(toml_run, lambda m: m["scenario"].update(path=str(fifo)))
    code = _in_thread(lambda: cli.main(["run", str(toml_run), "--out", str(tmp_path / "c"), "--no-progress",
                                        "--quiet"]))
    assert code == 0, capsys.readouterr().err


@pytest.mark.unit
def test_rerun_refuses_an_oversized_run_json(tmp_path, capsys):
    from armcosim.provenance import MAX_RUN_JSON_BYTES
    big = tmp_path / "run.json"
    with open(big, "wb") as f:
        f.truncate(MAX_RUN_JSON_BYTES + 1)        # sparse: no disk used
    code, _, err = run_cli(["run", big, "--out", tmp_path / "a", "--no-progress"], capsys)
    assert code == 2 and "more than the limit" in err, err
