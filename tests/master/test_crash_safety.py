"""Nothing lost, whatever happens (issue 15): streamed results, output-folder policy, signals, kills.

Root causes and their tests:

* results written only at the end, in place -> ``test_rows_are_on_disk_while_the_run_steps``,
  ``test_sigkill_at_random_moments_leaves_a_loadable_or_never_finished_folder``;
* an old run.json beside new rows -> ``test_existing_run_is_kept_unless_overwrite`` and the
  kill test (every kill goes into a folder holding an older, different run);
* two writers in one folder -> ``test_second_writer_is_refused_before_running``;
* ``--out`` a file / unwritable, disk full -> ``test_out_problems_are_one_line_before_simulating``;
* Ctrl-C inside a pythonfmu slave became an FMU 'fatal' -> ``test_signal_inside_a_python_slave_*``;
* SIGTERM lost everything -> ``test_cli_sigterm_and_sigint_exit_codes``.
"""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from armcosim import run_scenario
from armcosim.cli import main
from armcosim.outputs import DirLock, OutputError, folder_in_use
from armcosim.results import load, read_results_csv
from armcosim.signals import Interrupted
from testfmus.scenarios import scenario

pytestmark = [pytest.mark.fmu, pytest.mark.integration]

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def signal_fmu(fmu_dir):
    """The pythonfmu slave that signals its own process from inside do_step (built once)."""
    out = fmu_dir / "AmSignalTestSlave.fmu"
    if not out.exists():
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f",
                        str(HERE / "py_slaves" / "am_signal_test_slave.py"), "-d", str(fmu_dir)],
                       check=True, capture_output=True)
    return out


def _chain_text(*, stop=1.0, step=0.01, slope=1.0) -> str:
    """CSource (slope) -> CIntegrator -> CGain (k = 2)."""
    return scenario(stop=stop, step=step,
                    components={"src": ("CSource.fmu", f"slope = {slope}"), "int": "CIntegrator.fmu",
                                "gain": ("CGain.fmu", "k = 2.0")},
                    connections=[("src.y", "int.u"), ("int.y", "gain.u")])


def _chain(write_scenario, *, stop=1.0, step=0.01, slope=1.0, name="s.toml"):
    return write_scenario(_chain_text(stop=stop, step=step, slope=slope), name)


def _said(err: str) -> list[str]:
    """stderr's lines besides warnings (the chain's unfed gain.bypass is warned about, issue 24)."""
    return [line for line in err.splitlines() if ": warning: " not in line]


def _signal_slave(*, stop: float, step: float, parameters: str) -> str:
    """The signalling pythonfmu slave alone, as ``py``."""
    return scenario(stop=stop, step=step, components={"py": ("AmSignalTestSlave.fmu", parameters)})


# --------------------------------------------------------------------------- folder policy


def test_existing_run_is_kept_unless_overwrite(fmu_dir, write_scenario, tmp_path, capsys):
    path = _chain(write_scenario)
    out = tmp_path / "run"
    first = run_scenario(path, out=out)
    before = {n: (out / n).read_bytes() for n in ("run.json", "results.csv")}
    with pytest.raises(OutputError, match=r"already holds a run \(run.json, results.csv; status ok\); it is kept: "
                                          r"give --overwrite \(Python: overwrite=True\) to replace it"):
        run_scenario(path, out=out, set={"src.slope": 3.0})
    assert {n: (out / n).read_bytes() for n in before} == before          # untouched
    assert main(["run", str(path), "--out", str(out), "--set", "src.slope=3.0"]) == 2
    err = capsys.readouterr().err
    assert len(_said(err)) == 1 and "Traceback" not in err and str(out) in err
    second = run_scenario(path, out=out, set={"src.slope": 3.0}, overwrite=True)
    got = load(out)
    np.testing.assert_array_equal(got.data, second.data)                  # bit-identical round trip
    assert got.status == "ok" and got.metadata["overrides"] == {"set": {"src.slope": 3.0}}
    assert not np.array_equal(second["int.y"], first["int.y"])
    # --overwrite removes only armcosim's own files
    (out / "notes.txt").write_text("mine")
    run_scenario(path, out=out, overwrite=True)
    assert (out / "notes.txt").read_text() == "mine"


def test_second_writer_is_refused_before_running(fmu_dir, write_scenario, tmp_path):
    path = _chain(write_scenario)
    out = tmp_path / "busy"
    out.mkdir()
    with DirLock(out):
        assert folder_in_use(out)
        with pytest.raises(OutputError, match=r"busy: in use by another armcosim process \(pid \d+"):
            run_scenario(path, out=out)
        assert not (out / "run.json").exists() and not (out / "results.csv").exists()
    assert not folder_in_use(out)
    run_scenario(path, out=out)


def test_two_cli_runs_into_one_folder_at_once(fmu_dir, write_scenario, tmp_path):
    """Issue 15 item 1: two runs into the same --out at once gave one CSV with lines of both."""
    path = _chain(write_scenario, stop=20.0, step=1e-4)
    out = tmp_path / "both"
    # the Python stepping loop: the compiled one (master/fastloop.py) ends the first run before the second starts
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "ARMCOSIM_FASTLOOP": "0"}
    cmd = [sys.executable, "-m", "armcosim.cli", "run", str(path), "--out", str(out), "--quiet", "--no-progress"]
    a = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(out / "run.json")
    b = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    ra = a.communicate(timeout=300)
    assert b.returncode == 2 and "in use by another armcosim process" in b.stderr, b.stderr
    assert a.returncode == 0, ra[1]
    res = load(out)
    assert res.status == "ok" and len(res.data) == 200001


def test_read_only_out_is_refused_before_simulating(fmu_dir, write_scenario, tmp_path):
    # as a user: a folder without write permission; as root (CI, which ignores mode bits): a
    # read-only bind mount of the folder, so the same check runs on every machine
    path = _chain(write_scenario)
    ro = tmp_path / "ro"
    ro.mkdir()
    mounted = False
    if os.geteuid() == 0:
        for cmd in (["mount", "--bind", str(ro), str(ro)], ["mount", "-o", "remount,bind,ro", str(ro)]):
            done = subprocess.run(cmd, capture_output=True, text=True)
            if done.returncode != 0:
                if mounted:
                    subprocess.run(["umount", str(ro)])
                pytest.skip(f"root, and no read-only bind mount here: {done.stderr.strip()}")
            mounted = True
    else:
        ro.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="permission denied|read-only file system"):
            run_scenario(path, out=ro)
    finally:
        if mounted:
            subprocess.run(["umount", str(ro)], check=True)
        ro.chmod(0o700)


def test_out_problems_are_one_line_before_simulating(fmu_dir, write_scenario, tmp_path, capsys, monkeypatch):
    path = _chain(write_scenario)
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    assert main(["run", str(path), "--out", str(a_file)]) == 2
    err = capsys.readouterr().err
    assert _said(err) == [f"armcosim run: error: {a_file}: is a file; --out expects a folder (it is created when "
                          f"missing)"]
    under_file = a_file / "sub"
    assert main(["run", str(path), "--out", str(under_file)]) == 2
    err = capsys.readouterr().err
    assert _said(err)[0].startswith(f"armcosim run: error: {under_file}: cannot create the run folder: ")
    assert len(_said(err)) == 1
    # disk full: refused with the numbers before anything runs (statvfs reports 1 block free)
    import armcosim.outputs as outputs

    class Tiny:
        f_bavail, f_frsize = 1, 4096
    monkeypatch.setattr(outputs.os, "statvfs", lambda p: Tiny())
    full = tmp_path / "full"
    assert main(["run", str(path), "--out", str(full)]) == 2
    err = capsys.readouterr().err
    assert "results.csv needs about" in err and "but the device has 4 KiB free" in err
    assert not (full / "run.json").exists()


def test_write_error_during_the_run_is_one_line_exit_1(fmu_dir, write_scenario, tmp_path, capsys, monkeypatch):
    """ENOSPC while appending rows: the run stops as failed, the rows written are kept, one line, exit 1."""
    import errno

    import armcosim.outputs as outputs
    import armcosim.results as results

    path = _chain(write_scenario, stop=2.0, step=1e-3)
    monkeypatch.setattr(results, "FLUSH_ROWS", 100)
    real = outputs._write_all
    calls = [0]

    def failing(fd, data):
        if bytes(data[:1]).isdigit():           # a block of rows (not run.json, not the header)
            calls[0] += 1
            if calls[0] == 3:                   # the third block of rows hits a full disk
                raise OSError(errno.ENOSPC, "No space left on device")
        real(fd, data)
    monkeypatch.setattr(outputs, "_write_all", failing)
    out = tmp_path / "enospc"
    code = main(["run", str(path), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert len(_said(err)) == 1 and "results.csv: cannot append to the file: no space left on the device" in err
    res = load(out)
    assert res.status == "failed" and "no space left" in res.error
    assert len(res.data) >= 200 and res.data["time"][0] == 0.0


# --------------------------------------------------------------------------- streaming


def test_rows_are_on_disk_while_the_run_steps(fmu_dir, write_scenario, tmp_path, monkeypatch):
    """run.json says 'running' from the first step; rows reach results.csv during the run."""
    import armcosim.results as results
    from armcosim.master import Observer

    monkeypatch.setattr(results, "FLUSH_SECONDS", 0.0)     # every chunk of 256 steps
    path = _chain(write_scenario, stop=2.0, step=1e-3)
    out = tmp_path / "live"
    seen = []

    class Peek(Observer):
        def started(self, system, columns):
            pass

        def stepped(self, k, t, values):
            if k in (1000, 1900):
                seen.append(load(out))

        def finished(self, status):
            pass
    final = run_scenario(path, out=out, observers=[Peek()])
    assert [r.never_finished for r in seen] == [True, True]
    assert all("still going" in r.error for r in seen)
    assert 0 < len(seen[0].data) < len(seen[1].data) < len(final.data)
    n = len(seen[1].data)
    np.testing.assert_array_equal(seen[1].data, final.data[:n])
    done = load(out)
    assert done.status == "ok" and not done.partial and done.metadata["rows"] == 2001


def test_cut_last_line_is_dropped_and_said(tmp_path):
    d = tmp_path / "cut"
    d.mkdir()
    (d / "results.csv").write_text('"time","a.y"\n0,1\n0.5,2\n1,3')
    (d / "run.json").write_text(json.dumps({"status": "running", "columns": ["time", "a.y"]}))
    res = load(d)
    assert res.never_finished and res.partial and "never finished" in res.error
    np.testing.assert_array_equal(res["a.y"], [1.0, 2.0])
    data, cut = read_results_csv(d / "results.csv")
    assert cut == 1 and len(data) == 2
    (d / "results.csv").write_text('"time","a.y"\n0,1\n0.5\n1,3\n')
    with pytest.raises(OutputError, match=r"line 3 has 1 values, expected 2"):
        load(d)


def test_plot_says_partial_never_finished_and_refuses_empty_or_cut(fmu_dir, write_scenario, tmp_path, capsys):
    """Issue 15 item 6/7: plot on a half-written folder, a cut CSV or 0 rows gave tracebacks; a partial
    run was plotted without a word."""
    path = _chain(write_scenario)
    out = tmp_path / "p"
    run_scenario(path, out=out)
    assert main(["plot", str(out)]) == 0
    assert capsys.readouterr().err == ""
    assert (out / "plots" / "generic.png").exists() or list((out / "plots").glob("*.png"))
    assert main(["plot", str(out)]) == 2                                   # PNGs kept unless --overwrite
    assert "already holds plots (" in capsys.readouterr().err
    assert main(["plot", str(out), "--overwrite"]) == 0
    capsys.readouterr()
    # never finished: run.json 'running', last line cut
    meta = json.loads((out / "run.json").read_text())
    meta["status"] = "running"
    (out / "run.json").write_text(json.dumps(meta))
    text = (out / "results.csv").read_text()
    (out / "results.csv").write_text(text[:len(text) // 2])
    assert main(["plot", str(out), "--overwrite"]) == 0
    err = capsys.readouterr().err
    assert "note: " in err and "partial run (never finished)" in err and "Traceback" not in err
    # 0 rows, no results.csv, not a folder: one line, exit 2
    (out / "results.csv").write_text(text.splitlines()[0] + "\n")
    meta["status"] = "failed"
    (out / "run.json").write_text(json.dumps(meta))
    for target, words in ((out, "the run recorded no rows (status failed); nothing to plot"),
                          (tmp_path / "nope", "no such run folder"), (path, "is not a folder")):
        assert main(["plot", str(target)]) == 2
        err = capsys.readouterr().err
        assert words in err and len(_said(err)) == 1, err


# --------------------------------------------------------------------------- signals


def test_signal_inside_a_python_slave_stops_at_the_next_point_not_fatal(fmu_dir, signal_fmu, write_scenario,
                                                                        tmp_path):
    """Issue 15 item 2: Ctrl-C landing in a pythonfmu do_step became 'fmi2DoStep returned fatal'."""
    path = write_scenario(_signal_slave(stop=1.0, step=0.01, parameters="signal_at = 0.5, signum = 2"))
    with pytest.raises(Interrupted) as err:
        run_scenario(path, out=tmp_path / "sig")
    e = err.value
    assert isinstance(e, KeyboardInterrupt) and e.exit_code == 130
    assert "fatal" not in str(e) and "interrupted by SIGINT (Ctrl-C) at t = 0.51 s" in str(e)
    res = load(tmp_path / "sig")
    assert res.status == "interrupted" and res.partial
    np.testing.assert_allclose(res["time"][-1], 0.51, rtol=1e-12)       # the point after the step it landed in
    np.testing.assert_allclose(res["py.y"], res["time"], rtol=1e-12)    # every row complete and right


def test_cli_sigterm_and_sigint_exit_codes(fmu_dir, signal_fmu, write_scenario, tmp_path):
    for signum, code, name in ((signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "SIGINT")):
        path = write_scenario(_signal_slave(stop=1.0, step=0.01, parameters=f"signal_at = 0.3, signum = {int(signum)}"),
                              f"s{int(signum)}.toml")
        out = tmp_path / name
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
        done = subprocess.run([sys.executable, "-m", "armcosim.cli", "run", str(path), "--out", str(out),
                               "--no-progress"], env=env, capture_output=True, text=True, timeout=120)
        assert done.returncode == code, done.stderr
        assert "Traceback" not in done.stderr and f"interrupted by {name}" in done.stderr
        res = load(out)
        assert res.status == "interrupted" and res["time"][-1] == pytest.approx(0.31)


def test_an_fmu_that_aborts_the_process_leaves_the_rows_before(fmu_dir, signal_fmu, write_scenario, tmp_path,
                                                                monkeypatch):
    """Issue 15 item 1: an FMU calling abort() left nothing on disk."""
    path = write_scenario(_signal_slave(stop=2.0, step=0.001, parameters="abort_at = 1.5"))
    out = tmp_path / "abort"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run([sys.executable, "-c", _CHILD_FAST_FLUSH, str(path), str(out)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == -signal.SIGABRT, done.stderr
    res = load(out)
    assert res.never_finished and "never finished" in res.error
    # rows are appended every 256 steps here: all complete points up to the last chunk before t = 1.5 s
    assert 1.0 < res["time"][-1] < 1.5 and len(res.data) == round(res["time"][-1] / 0.001) + 1
    np.testing.assert_allclose(res["py.y"], res["time"], rtol=1e-12)


_CHILD_FAST_FLUSH = ("import sys; import armcosim.results as r; r.FLUSH_SECONDS = 0.0; "
                     "from armcosim.master import run_scenario; "
                     "run_scenario(sys.argv[1], out=sys.argv[2], progress=False)")


# --------------------------------------------------------------------------- SIGKILL at random moments


def _wait_for(p: Path, timeout: float = 60.0) -> None:
    t_end = time.monotonic() + timeout
    while not p.exists():
        if time.monotonic() > t_end:
            raise AssertionError(f"{p} did not appear")
        time.sleep(0.002)


def test_sigkill_at_random_moments_leaves_a_loadable_or_never_finished_folder(fmu_dir, write_scenario, tmp_path,
                                                                               monkeypatch):
    """20 SIGKILLs while stepping and while finishing, each into a folder holding an older, different run.

    Oracle: two uninterrupted runs (slope 1 = the old run, slope 2 = the new one).  After
    each kill the folder must either load as the complete new run (bit-identical), or as
    a never-finished new run whose rows are a bit-identical prefix of the new run's, or be
    refused as 'not a finished run' (killed between removing the old run and starting), or
    still hold the older run whole (killed between taking the folder and touching it): never
    old rows under a new run.json, never a new run.json over old rows.
    """
    # the Python stepping loop, here and in the children: the compiled one (master/fastloop.py)
    # steps this chain so fast that little of the run is left to kill while stepping
    monkeypatch.setenv("ARMCOSIM_FASTLOOP", "0")
    stop, step = 5.0, 1e-4
    path = _chain(write_scenario, stop=stop, step=step, slope=2.0)
    old_path = _chain(write_scenario, stop=stop, step=step, slope=1.0, name="old.toml")
    ref_new = run_scenario(path, out=tmp_path / "ref_new").data
    ref_old_dir = tmp_path / "ref_old"
    ref_old = run_scenario(old_path, out=ref_old_dir).data
    assert not np.array_equal(ref_old["int.y"], ref_new["int.y"])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    # the kills count from the child's new run.json ('running'); place them on a child's own time
    # from there to its finished run.json, measured once uninterrupted (timing this process's run
    # instead, the whole call in a long test session, put most 'while stepping' kills after the end)
    calib = tmp_path / "calibrate"
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(path), str(calib)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_until(lambda: b'"running"' in _read(calib / "run.json") or proc.poll() is not None)
    t0 = time.monotonic()
    _wait_until(lambda: b'"status": "ok"' in _read(calib / "run.json") or proc.poll() is not None)
    run_s = time.monotonic() - t0
    assert proc.wait(timeout=120) == 0 and b'"status": "ok"' in _read(calib / "run.json")
    full_size = (calib / "results.csv").stat().st_size
    rng = random.Random(15)
    # half while stepping, placed by the rows the child has written: results.csv grows only while it
    # steps (FLUSH_ROWS or FLUSH_SECONDS at a time; a target under 70 % is reached before its last rows),
    # so a size target lands mid-run however slow a loaded machine makes the child (a delay did not:
    # under load 14 of 20 kills came after the end); half around the end by time (writing the last
    # rows, fsync, run.json), measured on the child's own run above
    sizes = [rng.uniform(0.05, 0.7) * full_size for _ in range(10)] + [None] * 10
    delays = [0.0] * 10 + [rng.uniform(0.8 * run_s, 1.3 * run_s) for _ in range(10)]
    outcomes = {"complete": 0, "never finished": 0, "no run.json": 0, "old run intact": 0}
    for i in range(20):
        out = tmp_path / f"k{i}"
        out.mkdir()
        for n in ("run.json", "results.csv"):                       # an older, different run is there
            (out / n).write_bytes((ref_old_dir / n).read_bytes())
        proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(path), str(out)], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # wait until the child has the folder (the lock's holder note names it); two kills of
        # twenty land right then (between taking the folder and the new run.json); the others count
        # their delay from the new run.json ('running'), so that they land while stepping and
        # while finishing whatever the child's start-up costs on a loaded machine
        _wait_until(lambda: b'"pid": %d' % proc.pid in _read(out / ".armcosim.lock") or proc.poll() is not None)
        if i not in (0, 10):
            _wait_until(lambda: b'"running"' in _read(out / "run.json") or proc.poll() is not None)
            if sizes[i] is not None:
                _wait_until(lambda: _size(out / "results.csv") >= sizes[i] or proc.poll() is not None)
            time.sleep(delays[i])
        proc.kill()
        proc.wait()
        try:
            res = load(out)
        except OutputError as e:
            assert "no run.json" in str(e) or "is not a run folder" in str(e), e
            assert not (out / "results.csv").exists() or _csv_is_old(out, ref_old), f"kill {i}: mixed folder"
            outcomes["no run.json"] += 1
            continue
        assert res.metadata["overrides"] == {}
        if res.metadata["scenario"]["path"] == str(old_path):
            # killed after taking the folder but before touching it: the older run, whole and intact
            assert i in (0, 10), f"kill {i}: the old run.json is still there after the new run started"
            np.testing.assert_array_equal(res.data, ref_old)
            assert res.status == "ok" and not res.partial
            outcomes["old run intact"] += 1
            continue
        assert res.metadata["scenario"]["path"] == str(path)       # the new run's run.json ...
        n = len(res.data)
        np.testing.assert_array_equal(res.data, ref_new[:n])        # ... over the new run's rows only
        if res.never_finished:
            assert "never finished" in res.error and res.partial
            outcomes["never finished"] += 1
        else:
            assert res.status == "ok" and n == len(ref_new) and not res.partial
            outcomes["complete"] += 1
    assert sum(outcomes.values()) == 20
    assert outcomes["never finished"] >= 5, outcomes                # most kills land while stepping


# what `armcosim run --overwrite` does, without the CLI's start-up (it imports every command)
_CHILD = ("import sys; from armcosim.master import run_scenario; "
          "run_scenario(sys.argv[1], out=sys.argv[2], overwrite=True, progress=False)")


def _read(p: Path) -> bytes:
    try:
        return p.read_bytes()
    except OSError:
        return b""


def _wait_until(cond, timeout: float = 60.0) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > t_end:
            raise AssertionError("timed out")
        time.sleep(0.001)


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


def _csv_is_old(out: Path, ref_old) -> bool:
    data, _ = read_results_csv(out / "results.csv")
    return np.array_equal(data, ref_old[:len(data)])
