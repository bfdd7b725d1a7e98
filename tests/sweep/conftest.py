"""Shared by the sweep tests."""
from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture
def refused_before_running(capsys):
    """``check(args, out)``: ``armcosim sweep ARGS`` exits 2 with and without ``--dry-run``
    and runs nothing into ``out``; returns the two stderr texts (dry run first)."""
    from armcosim import cli

    def check(args: list[str], out: Path) -> list[str]:
        errs = []
        for extra in (["--dry-run"], []):
            assert cli.main(args + extra) == 2
            errs.append(capsys.readouterr().err)
            assert not (out / "sweep.csv").exists()             # nothing ran
        return errs
    return check
