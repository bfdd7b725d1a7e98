"""The README's light start: the core install (``pip install -e .``, no extras) runs, plots and analyses
the papers; what needs an extra says which (issue 28)."""
from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.integration

#: Runs armcosim with every distribution of the optional extras made unimportable (a meta path hook),
#: as on a core install.
_WITHOUT_EXTRAS = r"""
import importlib.abc, sys
BLOCKED = set(sys.argv[1].split(","))
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"No module named {name!r} (blocked: not in the core install)")
sys.meta_path.insert(0, Block())
from armcosim import cli
sys.exit(cli.main(sys.argv[2:]))
"""

#: Import names of the extras' distributions (pytest and sympy are the test suite's own).
EXTRA_MODULES = ("plotly", "pandas", "dask", "distributed", "cryptography", "ecospy", "libcosimpy", "tbb", "sympy")


def _run(*argv, cwd):
    return subprocess.run([sys.executable, "-c", _WITHOUT_EXTRAS, ",".join(EXTRA_MODULES), *argv],
                          capture_output=True, text=True, cwd=cwd, timeout=600)


def test_readme_names_every_extra_in_the_light_start():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    readme = (ROOT / "README.md").read_text()
    light = readme.split("**A lighter start, for the papers only.**", 1)[1].split("\n\n", 1)[0]
    assert "python3 -m pip install -e ." in light
    for name in extras:
        assert f"`{name}`" in light, name


def test_core_install_runs_plots_and_analyses_a_paper_case(fmu_dir, tmp_path):
    case1 = str(ROOT / "scenarios" / "fotouhi_case1.toml")
    done = _run("run", case1, "--stop", "0.3", "--out", "r", "--quiet", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    done = _run("plot", "r", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert any(Path(p).name == "estimates.png" for p in done.stdout.split())     # the paper's figure 3
    done = _run("analyze", "gains", "--kp", "225", "--kv", "30", cwd=tmp_path)
    assert done.returncode == 0 and "valid design" in done.stdout, done.stdout + done.stderr
    # the HTML view needs its extra and says so in one line (exit 1: the machine lacks a package, the
    # command line is fine)
    done = _run("plot", "r", "--html", "--out", "h", cwd=tmp_path)
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert "--html needs plotly, of the optional extra 'html': pip install -e '.[html]'" in done.stderr
