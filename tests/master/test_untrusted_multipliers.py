"""Files that multiply (issue 26): a few kilobytes that ask for gigabytes or hours.

Each crafted file is made by :mod:`crafted` (beside this file). ``armcosim validate`` (or
``sweep --dry-run`` for a ``[sweep]`` table) runs on it in a child process: it must exit
with one clear refusal (exit code 2, no traceback), leave nothing in its temp folder, and
its peak resident memory (``ru_maxrss`` of the child, an independent measure) must stay
under 200 MB, where before each took 2 GB or more, or never finished. The timeout is a
hang guard only (no speed is asserted here; ``benchmarks/untrusted_validate.py`` times them).
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import crafted

pytestmark = pytest.mark.integration

MAX_RSS_MB = 200


def _validate(target: Path, cmd: list[str], tmp: Path) -> tuple[int, str, float]:
    """(exit code, stderr, peak RSS in MB) of ``armcosim CMD target`` in a child process."""
    probe = textwrap.dedent("""
        import resource, subprocess, sys
        p = subprocess.run(sys.argv[1:], capture_output=True, text=True, timeout=120)
        sys.stderr.write(p.stderr)
        print(p.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    """)
    env = {**os.environ, "TMPDIR": str(tmp)}
    p = subprocess.run([sys.executable, "-c", probe, sys.executable, "-m", "armcosim.cli", *cmd, str(target)],
                       capture_output=True, text=True, timeout=150, cwd=target.parent, env=env)
    code, rss_kb = p.stdout.split()
    return int(code), p.stderr, int(rss_kb) / 1024


@pytest.mark.parametrize("name", list(crafted.VALIDATED))
def test_crafted_file_is_refused_in_little_memory(name, tmp_path, fmu_dir):
    make, cmd, word = crafted.VALIDATED[name]
    (tmp_path / "tmp").mkdir()
    (tmp_path / "files").mkdir()
    target = make(tmp_path / "files", fmu_dir)
    code, err, rss = _validate(target, cmd, tmp_path / "tmp")
    assert "Traceback" not in err, err
    if word is None:            # a valid file: it just has to pass (quickly enough not to time out)
        assert code == 0, err
    else:
        assert code == 2 and word in err, err
    assert rss < MAX_RSS_MB, f"{name}: peak RSS {rss:.0f} MB"
    assert list((tmp_path / "tmp").iterdir()) == []      # nothing left behind (the nested entry did)


@pytest.mark.unit
def test_line_numbers_are_found_in_linear_time():
    """The header scan on a line of 200000 spaces: the old regular expression needed ~1e15
    steps (cubic); the scan one pass. Run in a child process with a hang guard (a regular
    expression holds the GIL: a thread could not be given up on); the result is the
    oracle's: it is not a header (no closing bracket), and the keys around it keep their lines."""
    text = "[experiment]\nstop = 1\nx = [\n[" + " " * 200_000 + "1],\n]\n[components.g]\nfmu = \"a.fmu\"\n"
    code = "import json, sys\nfrom armcosim.scenario.lines import key_lines\nprint(json.dumps(key_lines(sys.stdin.read())))"
    try:
        done = subprocess.run([sys.executable, "-c", code], input=text, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("key_lines did not finish in 60 s on one long line")
    import json
    assert json.loads(done.stdout) == {"[experiment]": 1, "[experiment].stop": 2, "[experiment].x": 3,
                                       "[components.g]": 6, "[components].g": 6, "[components.g].fmu": 7,
                                       "[components].g.fmu": 7}, done.stderr


@pytest.mark.unit
def test_sweep_design_size_is_capped_before_a_point_is_made(monkeypatch):
    from armcosim.sweep.design import SweepSpecError, design
    with pytest.raises(SweepSpecError, match=r"1000000000 runs \(1000 x 1000 x 1000\)"):
        design({"a.x": "0:1:n=1000", "a.y": "0:1:n=1000", "a.z": "0:1:n=1000"})
    with pytest.raises(SweepSpecError, match="expected 1 to"):
        design({"a.x": "normal(0,1)x99999999999999"})
    monkeypatch.setenv("ARMCOSIM_MAX_SWEEP_RUNS", "8")
    assert len(design({"a.x": "0:1:n=2", "a.y": "0:1:n=4"})) == 8
    with pytest.raises(SweepSpecError, match="more than the limit of 8"):
        design({"a.x": "0:1:n=3", "a.y": "0:1:n=3"})


def test_value_references_beyond_32_bits_are_refused_not_truncated(tmp_path, fmu_dir):
    """CGain with its output's value reference + 2**32: a 32-bit fmi2ValueReference would
    silently read the real output; the check refuses the FMU instead."""
    import armcosim
    from armcosim.errors import ScenarioError
    from armcosim.master import resolve
    toml = crafted.wide_vr_fmu(tmp_path, fmu_dir)
    with pytest.raises(ScenarioError, match=r"valueReference 4294967297.*32 bits"):
        resolve(armcosim.scenario.load_scenario(toml))


def test_array_dimensions_count_as_their_product(tmp_path, fmu_dir, monkeypatch):
    """The cap counts the product of the dimensions: 3 elements pass a cap of 3, 4 do not."""
    from armcosim.errors import ScenarioError
    from armcosim.master.system import read_component_info
    monkeypatch.setenv("ARMCOSIM_MAX_VARIABLES", "3")
    with pytest.raises(ScenarioError, match="more than 3 variables"):
        read_component_info("g", crafted.dimension_fmu(tmp_path, fmu_dir, start=4).with_suffix(".fmu"))
    (tmp_path / "ok").mkdir()
    info = read_component_info("g", crafted.dimension_fmu(tmp_path / "ok", fmu_dir, start=3).with_suffix(".fmu"))
    assert [n for n in info.variables if n.startswith("y")] == ["y[1]", "y[2]", "y[3]"]


def test_the_deep_entry_no_longer_outlives_validate(tmp_path, fmu_dir):
    """The nested entry is refused from the central directory, before a folder is made."""
    from armcosim.archive import ArchiveError, open_archive
    ssp = crafted.deep_ssp(tmp_path, fmu_dir, depth=65)
    with pytest.raises(ArchiveError, match="nested 66 folders deep"):
        open_archive(ssp, what="SSP")
    (tmp_path / "ok").mkdir()
    ok = crafted.deep_ssp(tmp_path / "ok", fmu_dir, depth=63)
    with open_archive(ok, what="SSP") as a:
        assert any(n.count("/") == 63 for n in a.names)
