"""Every file and folder docs/architecture.md and the README's "What is here" table name
exists, so a newcomer following them never looks for a module that moved.

Oracle: the working tree itself.  A name with a folder part is looked up from the
repository root and from ``src/armcosim/``; a bare file name (``design.py`` in a list
under ``sweep/``) must exist somewhere under ``src/``, ``fmus/`` or ``tools/``.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[2]
_PATH = re.compile(r"`([A-Za-z0-9_.][A-Za-z0-9_./-]*(?:\.(?:py|c|h|toml|md)|/))`")


def _missing(text: str) -> list[str]:
    missing = []
    for name in sorted(set(_PATH.findall(text))):
        if name.startswith(".") and not name.startswith(".ci"):
            continue
        candidates = [ROOT / name, ROOT / "src" / "armcosim" / name]
        if "/" not in name.rstrip("/"):
            candidates += [p for d in ("src", "fmus", "tools") for p in (ROOT / d).rglob(name)]
        if not any(c.exists() for c in candidates):
            missing.append(name)
    return missing


def test_every_path_in_docs_architecture_md_exists():
    assert _missing((ROOT / "docs" / "architecture.md").read_text()) == []


def test_every_path_in_the_readmes_what_is_here_table_exists():
    readme = (ROOT / "README.md").read_text()
    table = readme.split("## What is here", 1)[1].split("\n## ", 1)[0]
    assert "src/armcosim/scenario/" in table
    assert _missing(table) == []
