"""scripts/mutation-check reads the killer of a mutation from pytest's short test summary only: a captured log
line that starts with ``ERROR`` (``ERROR    logger:file.py:37 message``) is not a test (it made two kills of the
directory run look like "not a kill" errors: the confirmation ran the log line as a test)."""
from __future__ import annotations

import importlib.machinery
import importlib.util
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "mutation-check"


def _module():
    loader = importlib.machinery.SourceFileLoader("mutation_check", str(SCRIPT))
    spec = importlib.util.spec_from_loader("mutation_check", loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


def test_the_first_failing_node_comes_from_the_summary_not_from_a_captured_log():
    lines = """F
=================================== FAILURES ===================================
___________________________ test_partial_flag ___________________________
------------------------------ Captured log call -------------------------------
ERROR    armcosim.fmu.src:log.py:37 [error] simulated failure in step from t=0.5 to t=0.6
=========================== short test summary info ============================
ERROR    armcosim.fmu.plant:log.py:37 [error] a log line printed late
FAILED tests/unit/test_results.py::test_partial_flag[a-b] - AssertionError: x - y
ERROR tests/master/test_x.py::test_y - RuntimeError
1 failed in 0.5s""".splitlines()
    assert _module().first_node_id(lines) == "tests/unit/test_results.py::test_partial_flag[a-b]"
    assert _module().first_node_id(["1 passed in 0.1s"]) is None


def test_an_error_at_collection_is_named():
    lines = ["=========================== short test summary info ============================",
             "ERROR tests/master/test_x.py - ImportError: no module", "1 error in 0.2s"]
    assert _module().first_node_id(lines) == "tests/master/test_x.py"
