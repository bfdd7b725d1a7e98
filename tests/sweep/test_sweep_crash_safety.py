"""Sweeps survive SIGKILL, SIGINT and SIGTERM at random moments (issue 15 items 2, 4, 5).

Root causes and their tests:

* sweep.csv rewritten from memory at most every 2 s (a crash lost finished runs) ->
  ``test_kill_or_interrupt_then_resume_equals_an_uninterrupted_sweep`` (the journal);
* Ctrl-C inside a run recorded as a failed run (kept by resume) -> the same test: after a
  SIGINT no row is failed, and the run in flight is simply run again on resume;
* SIGTERM to a pool sweep left an orphaned worker -> ``test_pool_workers_end_with_their_parent``;
* two sweeps into one folder lost one sweep's rows -> ``test_second_sweep_into_a_busy_folder_is_refused``
  and ``test_a_different_sweep_merges_and_overwrite_starts_afresh``.
"""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

import armcosim.sweep as sw
from armcosim.sweep.journal import Journal
from armcosim.sweep.runner import JOURNAL_NAME
from armcosim.sweep.table import read_table, write_table
from armcosim.outputs import DirLock, OutputError

pytestmark = [pytest.mark.fmu, pytest.mark.integration]

from testfmus import build_c_fmu, gcc_available
from testfmus.scenarios import source_into

VARY = {"src.slope": "1:10:1"}

_CHILD = """
import sys
from armcosim.signals import exit_code_for
from armcosim.sweep import sweep
try:
    sweep(sys.argv[1], {"src.slope": "1:10:1"}, out=sys.argv[2], workers=int(sys.argv[3]), progress=False)
except KeyboardInterrupt as e:
    print(e, file=sys.stderr)
    sys.exit(exit_code_for(e))
"""


@pytest.fixture(scope="module")
def c_scenario(tmp_path_factory):
    if not gcc_available():
        pytest.skip("gcc is needed to build the C test FMUs")
    d = tmp_path_factory.mktemp("sweepfmus")
    build_c_fmu("source", d)
    build_c_fmu("integrator", d)
    path = d / "chain.toml"
    path.write_text(source_into(stop=1.0, step="1e-4", tail='[metadata]\nsummary = ["int.y"]\n'))
    return path


@pytest.fixture(scope="module")
def reference(c_scenario, tmp_path_factory):
    """An uninterrupted sweep: the oracle (its table, and its wall time to place the signals)."""
    out = tmp_path_factory.mktemp("ref")
    t0 = time.monotonic()
    res = sw.sweep(c_scenario, VARY, out=out, workers=0, progress=False)
    assert res.failed == 0 and len(res) == 10
    return res, time.monotonic() - t0


def _comparable(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def _env(tag: str = "") -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "ARMCOSIM_TEST_TAG": tag}


def _journal_keys(out: Path) -> list[str]:
    text = (out / JOURNAL_NAME).read_text()
    return [json.loads(line)["key"] for line in text.splitlines() if line.endswith("}")]


def test_kill_or_interrupt_then_resume_equals_an_uninterrupted_sweep(c_scenario, reference, tmp_path):
    ref, sweep_s = reference
    rng = random.Random(1999)
    # Half the signals land at a random moment of the sweep's wall time (which the machine's load
    # stretches), half once the journal holds a random number of finished runs: those interrupt
    # the sweep in the middle whatever the load, so the count asserted below cannot depend on it.
    plan = [(signal.SIGKILL, "delay", rng.uniform(0, sweep_s)) for _ in range(3)] + \
           [(signal.SIGKILL, "rows", rng.randint(1, 8)) for _ in range(2)] + \
           [(signal.SIGINT, "delay", rng.uniform(0, sweep_s)) for _ in range(3)] + \
           [(signal.SIGINT, "rows", rng.randint(1, 8)) for _ in range(2)]
    interrupted_mid_sweep = 0
    for i, (sig, mode, when) in enumerate(plan):
        out = tmp_path / f"s{i}"
        proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(c_scenario), str(out), "0"], env=_env(),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t_end = time.monotonic() + 60
        while not (out / JOURNAL_NAME).exists() and proc.poll() is None and time.monotonic() < t_end:
            time.sleep(0.002)
        if mode == "delay":
            time.sleep(when)
        else:
            while proc.poll() is None and time.monotonic() < t_end and \
                    len(_journal_keys(out)) < when:
                time.sleep(0.002)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        before = Journal(out / JOURNAL_NAME).open()
        finished = dict(before.rows)
        before.close()
        if sig == signal.SIGINT and proc.returncode == -signal.SIGINT:
            assert len(finished) == 10, err     # landed after sweep() returned, as the interpreter exits
        elif sig == signal.SIGINT and proc.returncode != 0:
            assert proc.returncode == 130, err
            assert "sweep interrupted after" in err and "rerun the same command to resume" in err, err
        elif sig == signal.SIGKILL:
            assert proc.returncode in (-9, 0), err
        assert all(r["status"] == "ok" for r in finished.values()), "a signal became a failed run"
        if 0 < len(finished) < 10:
            interrupted_mid_sweep += 1
        again = sw.sweep(c_scenario, VARY, out=out, workers=0, progress=False)
        assert (again.ran, again.skipped) == (10 - len(finished), len(finished))
        assert again.failed == 0
        assert _comparable(again.rows) == _comparable(ref.rows), f"attempt {i} ({sig.name}, {mode} {when})"
        keys = _journal_keys(out)
        assert sorted(keys) == sorted(set(keys)) and len(keys) == 10      # every finished run kept once
        # the derived table says the same (what the user opens)
        assert _comparable(read_table(out / "sweep.csv")) == _comparable(ref.rows)
    assert interrupted_mid_sweep >= 4     # the four row-counted signals at least


def _processes_with_tag(tag: str) -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if f"ARMCOSIM_TEST_TAG={tag}".encode() in (d / "environ").read_bytes().split(b"\0"):
                pids.append(int(d.name))
        except OSError:
            continue
    return pids


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_pool_workers_end_with_their_parent(c_scenario, reference, tmp_path, sig):
    """Issue 15 item 5: SIGTERM to a pool sweep left a worker blocked on a pipe."""
    tag = uuid.uuid4().hex
    out = tmp_path / "pool"
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(c_scenario), str(out), "2"], env=_env(tag),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t_end = time.monotonic() + 120
    while len(_processes_with_tag(tag)) < 3 and proc.poll() is None and time.monotonic() < t_end:
        time.sleep(0.01)                                      # the parent and its two workers
    assert proc.poll() is None, proc.communicate()
    time.sleep(0.3)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == (143 if sig == signal.SIGTERM else -9), err
    t_end = time.monotonic() + 10
    while _processes_with_tag(tag) and time.monotonic() < t_end:
        time.sleep(0.05)
    assert _processes_with_tag(tag) == [], "orphaned sweep workers"
    before = Journal(out / JOURNAL_NAME).open()
    assert all(r["status"] == "ok" for r in before.rows.values())
    before.close()
    again = sw.sweep(c_scenario, VARY, out=out, workers=0, progress=False)
    assert again.failed == 0 and _comparable(again.rows) == _comparable(reference[0].rows)


def test_second_sweep_into_a_busy_folder_is_refused(c_scenario, tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    with DirLock(out):
        with pytest.raises(OutputError, match="in use by another armcosim process"):
            sw.sweep(c_scenario, VARY, out=out, workers=0, progress=False)
    assert not (out / "sweep.csv").exists()


def test_a_different_sweep_is_refused_merge_adds_it_overwrite_starts_afresh(c_scenario, tmp_path, capsys):
    """Issue 25: a different design, or the scenario file edited, merged into the table without a word
    (run numbers repeated, nothing told the scenario versions apart, sweep.json described only the last)."""
    from armcosim.cli import main

    out = tmp_path / "merge"
    a = sw.sweep(c_scenario, {"src.slope": "[1, 2]"}, out=out, workers=0, progress=False)
    with pytest.raises(OutputError, match="holds the runs of a different sweep: its design differs \\(vary\\)"):
        sw.sweep(c_scenario, {"src.slope": "[2, 3]"}, out=out, workers=0, progress=False)
    edited = c_scenario.parent / "edited.toml"                      # beside its FMUs
    edited.write_text(c_scenario.read_text() + "\n# edited\n")
    code = main(["sweep", str(edited), "--out", str(out), "--vary", "src.slope=[1, 2]", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "the scenario file has changed since" in err and "--merge" in err and "--overwrite" in err
    assert len(_journal_keys(out)) == 2                              # nothing ran
    b = sw.sweep(c_scenario, {"src.slope": "[2, 3]"}, out=out, workers=0, progress=False, merge=True)
    assert (a.ran, b.ran, b.skipped, len(b)) == (2, 1, 1, 3)        # no row of either sweep lost
    assert {(r["design"], r["src.slope"]) for r in b.rows} == {(0, 1.0), (0, 2.0), (1, 3.0)}
    meta = json.loads((out / "sweep.json").read_text())
    assert all(r["scenario_sha256"] == meta["designs"][r["design"]]["scenario_sha256"] for r in b.rows)
    assert [d["vary"] for d in meta["designs"]] == [{"src.slope": "[1, 2]"}, {"src.slope": "[2, 3]"}]
    again = sw.sweep(c_scenario, {"src.slope": "[1, 2]"}, out=out, workers=0, progress=False)   # a known design
    assert (again.ran, again.skipped) == (0, 2)
    c = sw.sweep(c_scenario, {"src.slope": "[5]"}, out=out, workers=0, progress=False, overwrite=True)
    assert (c.ran, len(c)) == (1, 1) and len(_journal_keys(out)) == 1


def test_a_legacy_table_without_journal_is_imported(c_scenario, reference, tmp_path):
    """A sweep.csv of an older armcosim resumes; its false failures (Ctrl-C inside a slave) are run again."""
    out = tmp_path / "legacy"
    out.mkdir()
    ref = reference[0]
    rows = [dict(r) for r in ref.rows[:4]]
    rows[3].update(status="failed", message="src: fmi2DoStep returned fatal ... KeyboardInterrupt")
    write_table(out / "sweep.csv", rows, ref.columns)
    res = sw.sweep(c_scenario, VARY, out=out, workers=0, progress=False)
    assert (res.ran, res.skipped) == (7, 3)
    assert _comparable(res.rows) == _comparable(ref.rows)


def test_an_fmu_that_aborts_a_serial_sweep_loses_no_finished_run(tmp_path):
    """Issue 15 item 4: an FMU calling abort() in a serial sweep lost the finished runs."""
    if not gcc_available():
        pytest.skip("gcc is needed")
    d = tmp_path / "fmus"
    d.mkdir()
    slave = Path(__file__).resolve().parents[1] / "master" / "py_slaves" / "am_signal_test_slave.py"
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(slave), "-d", str(d)], check=True,
                   capture_output=True)
    scenario = d / "abort.toml"
    scenario.write_text("""
[experiment]
stop = 0.1
step = 0.001
[components.py]
fmu = "AmSignalTestSlave.fmu"
[metadata]
summary = ["py.y"]
""")
    out = tmp_path / "out"
    child = ("import sys; from armcosim.sweep import sweep; "
             "sweep(sys.argv[1], {'py.abort_at': '[1e300, 2e300, 0.05, 3e300]'}, out=sys.argv[2], workers=0, "
             "progress=False)")
    done = subprocess.run([sys.executable, "-c", child, str(scenario), str(out)], env=_env(), capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == -signal.SIGABRT, done.stderr
    j = Journal(out / JOURNAL_NAME).open()
    assert sorted(r["run"] for r in j.rows.values()) == [0, 1] and all(r["status"] == "ok" for r in j.rows.values())
    j.close()
    # resumed on a pool: the aborting run kills its worker (recorded as failed), the others are kept or run
    res = sw.sweep(scenario, {"py.abort_at": "[1e300, 2e300, 0.05, 3e300]"}, out=out, workers=1, progress=False)
    assert (res.ran, res.skipped) == (2, 2)
    status = {r["run"]: r["status"] for r in res.rows}
    assert status == {0: "ok", 1: "ok", 2: "failed", 3: "ok"}
    assert "worker process died" in next(r["message"] for r in res.rows if r["run"] == 2)


def test_killed_pool_workers_leave_no_extraction_folder(c_scenario, reference, tmp_path):
    """Issue 25: every interrupted pool sweep left each killed worker's FMU extraction folder in TMPDIR.

    The workers' TMPDIR is a folder of the parent's, which it removes once the pool is down.
    SIGTERM is sent once the parent and both workers exist and a run is in the journal.
    """
    tag = uuid.uuid4().hex
    out = tmp_path / "pool"
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(c_scenario), str(out), "2"],
                            env={**_env(tag), "TMPDIR": str(tmp)}, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    t_end = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < t_end and not (
            len(_processes_with_tag(tag)) >= 3 and (out / JOURNAL_NAME).exists() and _journal_keys(out)):
        time.sleep(0.01)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert list(tmp.iterdir()) == [], "extraction folders left behind by the killed workers"


def test_a_bad_sweep_table_is_said_of_the_file_not_of_a_vary_never_given(c_scenario):
    """Issue 25: a [sweep].vary naming no variable of the FMU was reported as '--vary src.slop: ...'."""
    path = c_scenario.parent / "with_table.toml"                    # beside its FMUs
    path.write_text(c_scenario.read_text() + '\n[sweep]\nvary = { "src.slop" = [1, 2] }\n')
    with pytest.raises(sw.SweepSpecError) as err:
        sw.sweep(path, None, workers=0, progress=False)
    text = str(err.value)
    assert "with_table.toml: line" in text and "[sweep].vary.src.slop: " in text and "has no variable 'slop'" in text
    assert "--vary" not in text
