"""Write errors and unusable paths (issue 25): run.json says failed, every OSError is one line.

Findings and their tests:

* disk full / the file-size limit mid-run left run.json 'running' (the docs promise 'failed') ->
  ``test_file_size_limit_mid_run_finalises_run_json_as_failed`` (a real RLIMIT_FSIZE in a child);
* FMU extraction hitting EFBIG (or ENOSPC) ended in a traceback ->
  ``test_fmu_extraction_over_the_file_size_limit_is_one_line``;
* a path component over 255 bytes ended in a traceback -> ``test_a_name_over_255_bytes_is_one_line``.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from armcosim.results import load
from testfmus.scenarios import scenario

pytestmark = [pytest.mark.fmu, pytest.mark.integration]

HERE = Path(__file__).resolve().parent

_LIMITED = """
import resource, sys
limit = int(sys.argv[1])
resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))   # Python ignores SIGXFSZ: writes fail with EFBIG
from armcosim.cli import main
sys.exit(main(sys.argv[2:]))
"""


def _chain(write_scenario, *, stop: float) -> Path:
    return write_scenario(scenario(stop=stop, step=1e-3,
                                   components={"src": ("CSource.fmu", "slope = 1.0"), "int": "CIntegrator.fmu",
                                               "gain": ("CGain.fmu", "k = 2.0")},
                                   connections=[("src.y", "int.u"), ("int.y", "gain.u")]))


def _said(stderr: str) -> list[str]:
    """The lines of stderr besides warnings (the chain's unfed gain.bypass is warned about)."""
    return [line for line in stderr.splitlines() if ": warning: " not in line]


def _child(limit: int, args, tmp: Path) -> subprocess.CompletedProcess:
    tmp.mkdir(exist_ok=True)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), "TMPDIR": str(tmp)}
    return subprocess.run([sys.executable, "-c", _LIMITED, str(limit), *args], env=env, capture_output=True,
                          text=True, timeout=180)


def test_file_size_limit_mid_run_finalises_run_json_as_failed(fmu_dir, write_scenario, tmp_path):
    path = _chain(write_scenario, stop=30.0)        # 30001 rows of 4 columns: about 1.5 MB of results.csv
    out = tmp_path / "limited"
    done = _child(300_000, ["run", str(path), "--out", str(out), "--no-progress"], tmp_path / "tmp")
    assert done.returncode == 1, done.stderr
    assert len(_said(done.stderr)) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "results.csv: cannot append to the file: the file would be larger than the file-size limit" in done.stderr
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and "file-size limit" in meta["error"]
    res = load(out)
    assert res.status == "failed" and len(res.data) > 1000 and (out / "results.csv").stat().st_size <= 300_000
    assert res.data["time"][0] == 0.0 and res.data["time"][-1] == pytest.approx((len(res.data) - 1) * 1e-3)


def test_fmu_extraction_over_the_file_size_limit_is_one_line(fmu_dir, write_scenario, tmp_path):
    """The pythonfmu slave's binary (over 100 kB) cannot be extracted under a 100 kB file-size limit."""
    fmu = fmu_dir / "AmSignalTestSlave.fmu"
    if not fmu.exists():
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f",
                        str(HERE / "py_slaves" / "am_signal_test_slave.py"), "-d", str(fmu_dir)],
                       check=True, capture_output=True)
    path = write_scenario(scenario(stop=0.1, step=0.01, components={"py": ("AmSignalTestSlave.fmu", "")}))
    out = tmp_path / "efbig"
    done = _child(100_000, ["run", str(path), "--out", str(out), "--no-progress"], tmp_path / "tmp")
    assert done.returncode in (1, 2) and "Traceback" not in done.stderr, done.stderr
    assert len(_said(done.stderr)) == 1, done.stderr
    assert "AmSignalTestSlave.fmu: cannot extract the FMU" in done.stderr and "file-size limit" in done.stderr
    assert list((tmp_path / "tmp").iterdir()) == []


def test_a_name_over_255_bytes_is_one_line(fmu_dir, write_scenario, tmp_path, capsys):
    from armcosim.cli import main

    path = _chain(write_scenario, stop=0.01)
    long = tmp_path / ("a" * 300)
    for args in (["run", str(path), "--out", str(long)], ["run", str(long) + ".toml"], ["plot", str(long)],
                 ["inspect", str(long) + ".fmu"], ["export-ssp", str(path), "-o", str(long) + ".ssp"],
                 ["sweep", str(path), "--out", str(long), "--vary", "src.slope=[1]"]):
        code = main(args)
        err = capsys.readouterr().err
        assert code == 2, (args[0], err)
        assert len(_said(err)) == 1 and "longer than the file system allows" in err, (args[0], err)
