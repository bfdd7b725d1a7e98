"""Every test says its kind by a marker (STYLE.md principle 13): ``unit``, ``fmu``,
``integration`` or ``slow`` (registered in pyproject, ``--strict-markers``), so
``pytest -m unit`` and friends select whole tiers. Checked on the whole suite's collection,
in a separate pytest process (this test may run alone)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[2]
KINDS = ("unit", "fmu", "integration", "slow")


def test_every_test_has_a_kind_marker():
    done = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                           "-m", "not (" + " or ".join(KINDS) + ")", str(ROOT / "tests")],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert done.returncode in (0, 5), done.stdout + done.stderr       # 5: nothing selected
    unmarked = [line for line in done.stdout.splitlines() if "::" in line]
    assert unmarked == [], "tests without a kind marker (" + ", ".join(KINDS) + "):\n" + "\n".join(unmarked)
