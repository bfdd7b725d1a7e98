"""Every ``armcosim CMD --help`` reads as plain text: no reStructuredText markup leaking from
a module docstring (``armcosim host-env`` showed ````armcosim host-env````), and every command
that takes a scenario says it takes an SSP archive too (they all read one).

Oracle: the help texts argparse prints, built from the real command modules.
"""
from __future__ import annotations

import pytest

from armcosim import cli

pytestmark = pytest.mark.unit


def _helps():
    parser, _ = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    out = {"": parser.format_help()}
    for name, p in sub.choices.items():
        out[name] = p.format_help()
        for a in p._actions:                                   # analyze gains / analyze sweep
            if getattr(a, "choices", None) and isinstance(a.choices, dict):
                out.update({f"{name} {n}": q.format_help() for n, q in a.choices.items()})
    return out


def test_no_command_help_shows_rst_markup():
    helps = _helps()
    assert {"run", "validate", "sweep", "export-ssp", "host-env", "analyze", "analyze gains"} <= set(helps)
    assert [name for name, text in helps.items() if "``" in text] == []


@pytest.mark.parametrize("command", ["run", "validate", "sweep", "export-ssp"])
def test_commands_taking_a_scenario_say_ssp_works_too(command):
    assert ".toml (or .ssp) file" in " ".join(_helps()[command].split())
