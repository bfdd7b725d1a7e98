"""``python3 build_fmus.py`` says where each FMU went as a path the user can open: it printed
``built fmus/TwoLinkArm.fmu`` (relative to ``build/``) for ``build/fmus/TwoLinkArm.fmu``.

Oracle: the file written, opened by the path printed, from the folder the command ran in.
"""
from __future__ import annotations

import pytest
from fmubuild import cli

pytestmark = pytest.mark.unit


def test_built_paths_are_relative_to_the_current_folder(tmp_path, monkeypatch, capsys):
    out = tmp_path / "build" / "fmus"
    out.mkdir(parents=True)
    fmu = out / "TwoLinkArm.fmu"
    fmu.write_bytes(b"PK")
    monkeypatch.chdir(tmp_path)
    assert cli._report([fmu], out, check=False, quiet=False) == 0
    shown = capsys.readouterr().out.split()[1]
    assert shown == "build/fmus/TwoLinkArm.fmu" and (tmp_path / shown).read_bytes() == b"PK"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)                    # not under the current folder: the absolute path
    cli._report([fmu], out, check=False, quiet=False)
    assert capsys.readouterr().out.split()[1] == str(fmu.resolve())
