"""String columns on disk (issue 25): streamed like every column, lossless, results.csv stays fmpy's.

Findings and their tests:

* a run recording a String wrote no row until the end (SIGKILL 6 s in: 0 rows) ->
  ``test_a_string_run_killed_while_stepping_keeps_its_rows``;
* a newline came back from ``load()`` without it, NUL was cut ->
  ``test_hostile_strings_round_trip_through_save_and_load``,
  ``test_strings_from_an_fmu_round_trip_and_results_csv_is_fmpys``;
* ``fmpy.util.read_csv`` failed on any results.csv with a String column ->
  ``test_strings_from_an_fmu_round_trip_and_results_csv_is_fmpys``;
* a String starting with ``=`` landed as a spreadsheet formula -> the same test (its cell);
* an Enumeration value outside its items passed validate ->
  ``test_an_enumeration_value_outside_its_items_is_refused_by_validate`` (here for want of a better home);
* a NUL in a String parameter was cut by the C interface without a word ->
  ``test_a_nul_in_a_string_parameter_is_refused_by_validate``.

Oracle: the strings themselves (what went in must come out, character for character) and
the Stopper FMU's documented output ``echo = label + ":" + note`` (tools/testfmus/c/stopper.c).
"""
from __future__ import annotations

import csv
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

import armcosim
from armcosim.cli import main
from armcosim.results import SimulationResult, decode_string_cell, encode_string_cell, load

pytestmark = [pytest.mark.fmu, pytest.mark.integration]

HOSTILE = ["", "plain", "new\nline", "cr\rlf\r\n", 'say "hi", x', "a,b,,c", "tab\there", "nul\0byte",
           "back\\slash", "\\n (two characters)", "\\0", "=1+2", "+SUM(A1)", "-3", "@cmd", "'quoted",
           "''", "=HYPERLINK(\"http://x\")", "ünïcödé ✓ 𝄞", "\x01\x1f\x7f", "\ud800 lone surrogate",
           "trailing backslash\\", "ends with newline\n"]


def _stopper(label_toml: str, *, stop: float) -> str:
    return f"""
[experiment]
stop = {stop}
step = 0.001
[components.s]
fmu = "Stopper.fmu"
parameters = {{ stop_time = 1e9, label = {label_toml} }}
"""


def test_encoding_is_lossless_for_hostile_and_random_strings():
    """decode(encode(x)) == x for every hostile string and 2000 random ones over all code points."""
    rng = random.Random(25)
    pool = [chr(c) for c in range(0, 0x250)] + ["\ud800", "\udfff", "𝄞", "✓", "\\", '"', "'", "="]
    randoms = ["".join(rng.choice(pool) for _ in range(rng.randrange(0, 12))) for _ in range(2000)]
    for x in HOSTILE + randoms:
        cell = encode_string_cell(x)
        assert "\n" not in cell and "\r" not in cell and "\0" not in cell, repr(x)
        (field,) = next(csv.reader([cell]))
        assert not field.startswith(("=", "+", "-", "@")), repr(x)
        assert decode_string_cell(field) == x, repr(x)


def test_hostile_strings_round_trip_through_save_and_load(tmp_path):
    n = len(HOSTILE)
    data = np.empty(n, dtype=[("time", np.float64), ("a.y", np.float64), ("a.s", object), ("b.t", object)])
    data["time"] = np.arange(n) * 0.1
    data["a.y"] = np.arange(n) ** 2
    data["a.s"] = HOSTILE
    data["b.t"] = HOSTILE[::-1]
    SimulationResult(data=data, metadata={"status": "ok"}).save(tmp_path / "r")
    back = load(tmp_path / "r")
    assert list(back["a.s"]) == HOSTILE and list(back["b.t"]) == HOSTILE[::-1]
    np.testing.assert_array_equal(back["a.y"], data["a.y"])
    assert back.columns == ["time", "a.y", "a.s", "b.t"] and back.status == "ok"


def test_strings_from_an_fmu_round_trip_and_results_csv_is_fmpys(kinds_dir, write_scenario, tmp_path):
    from fmpy.util import read_csv

    label = '=1+2 "x", y\nsecond line ✓'
    path = write_scenario(_stopper(json.dumps(label), stop=0.05))
    out = tmp_path / "run"
    res = armcosim.run_scenario(path, out=out)
    assert set(res["s.echo"]) == {label + ":"}
    back = load(out)
    assert list(back["s.echo"]) == [label + ":"] * 51          # 0 .. 0.05 s at 1 ms
    # results.csv is numbers only: fmpy's reader takes it, and agrees with load()
    traj = read_csv(out / "results.csv")
    assert "s.echo" not in traj.dtype.names
    np.testing.assert_array_equal(traj["time"], back["time"])
    np.testing.assert_array_equal(traj["s.y"], back["s.y"])
    # strings.csv: one line per row, the cell escaped and shown as text (not a formula)
    lines = (out / "strings.csv").read_text(encoding="utf-8").splitlines()
    assert lines[0] == '"time","s.echo"' and len(lines) == 52
    assert lines[1] == '0.0,"\'=1+2 ""x"", y\\nsecond line ✓:"'


def test_a_nul_in_a_string_parameter_is_refused_by_validate(kinds_dir, write_scenario, capsys):
    path = write_scenario(_stopper('"cut\\u0000here"', stop=0.05))
    code = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "s.label" in err and "NUL" in err and "Traceback" not in err


def test_a_string_run_killed_while_stepping_keeps_its_rows(kinds_dir, write_scenario, tmp_path):
    """SIGKILL once rows are on disk (placed by the row count seen, not by a sleep)."""
    label = 'k "1",\n2'
    path = write_scenario(_stopper(json.dumps(label), stop=1e4))
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    child = ("import sys; import armcosim.results as r; r.FLUSH_SECONDS = 0.0; "
             "from armcosim.master import run_scenario; run_scenario(sys.argv[1], out=sys.argv[2], progress=False)")
    p = subprocess.Popen([sys.executable, "-c", child, str(path), str(out)], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        t_end = time.monotonic() + 120
        while True:
            s = out / "strings.csv"
            if s.exists() and s.read_bytes().count(b"\n") > 600:
                break
            assert p.poll() is None, p.stderr.read().decode()
            assert time.monotonic() < t_end, "no String rows reached the disk while the run stepped"
            time.sleep(0.01)
        p.kill()
    finally:
        p.kill()
        p.wait()
        p.stderr.close()
    res = load(out)
    assert res.never_finished and len(res.data) >= 512
    assert set(res["s.echo"]) == {label + ":"}
    np.testing.assert_allclose(res["time"], np.arange(len(res.data)) * 1e-3, rtol=0, atol=1e-12)


def test_an_enumeration_value_outside_its_items_is_refused_by_validate(kinds_dir, write_scenario, capsys):
    """Issue 25: e_in = 5 (items 1 off, 2 slow, 3 fast) passed validate and failed only at run start."""
    path = write_scenario("""
[experiment]
stop = 0.1
step = 0.1
[components.a]
fmu = "AllTypes3.fmu"
parameters = { e_in = 5 }
""")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "e_in" in err and "expected one of the items of its enumeration type: 1 (off), 2 (slow), 3 (fast); " \
                            "got 5" in err, err
    ok = write_scenario(path.read_text().replace("e_in = 5", "e_in = 3"), "ok.toml")
    assert main(["validate", str(ok)]) == 0, capsys.readouterr().err
