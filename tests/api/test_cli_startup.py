"""``armcosim --help`` imports no command module; each command's line of help is its own."""
from __future__ import annotations

import subprocess
import sys

import pytest

from armcosim import cli

pytestmark = pytest.mark.unit


def test_help_lines_match_the_commands_own():
    parser, modules = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    own = {a.dest: a.help for a in sub._choices_actions}
    for name, _ in cli.COMMANDS + cli.paper_commands():
        assert cli.HELP.get(name) == own[name], name


def _imported_by(argv: list[str], modules: tuple[str, ...]) -> list[str]:
    """Which of ``modules`` ``cli.main(argv)`` imports, run in a fresh interpreter (output
    swallowed, SystemExit from --help caught)."""
    code = ("import sys, contextlib, io\n"
            "from armcosim import cli\n"
            "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
            f"    try: cli.main({argv!r})\n"
            "    except SystemExit: pass\n"
            f"print(','.join(m for m in {modules!r} if m in sys.modules))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return [m for m in done.stdout.strip().split(",") if m]


def test_top_level_help_imports_no_heavy_module():
    heavy = _imported_by(["--help"], ("numpy", "scipy", "fmpy", "matplotlib", "control", "armcosim.master",
                                      "armcosim.cli.run", "armcosim.cli.sweep"))
    assert heavy == [], f"imported by 'armcosim --help': {heavy}"


def test_validate_imports_no_plotting_or_analysis():
    heavy = _imported_by(["validate", "/nonexistent.toml"], ("matplotlib", "control", "scipy.signal", "armcosim.sweep"))
    assert heavy == [], f"imported by 'armcosim validate': {heavy}"


def test_a_command_runs_with_its_parser_built(capsys):
    assert cli.main(["validate", "/nonexistent.toml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("armcosim validate: error: /nonexistent.toml") and "Traceback" not in err
