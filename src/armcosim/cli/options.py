"""The master's subcommands of ``armcosim``: run, validate, inspect (see :mod:`armcosim.cli`)."""
from __future__ import annotations

import argparse

from ..errors import ScenarioError
from ..scenario import parse_override_value


def add_override_arguments(p: argparse.ArgumentParser) -> None:
    """``--set``, ``--stop``, ``--step``, ``--algorithm``, ``--fmu-path``, ``--strict``."""
    p.add_argument("--set", action="append", default=None, metavar="COMP.VAR=VALUE",
                   help="override a parameter (TOML value: 3.0, true, [1, 2], or a bare word as a string); repeatable")
    p.add_argument("--stop", type=float, default=None, metavar="T", help="override the stop time (s)")
    p.add_argument("--step", type=float, default=None, metavar="H", help="override the base step (s)")
    p.add_argument("--algorithm", default=None, metavar="NAME", help="override the algorithm: jacobi, gauss-seidel or jacobi-sampled")
    p.add_argument("--fmu-path", action="append", default=None, metavar="DIR",
                   help="extra folder to search for FMUs (repeatable; also $ARMCOSIM_FMU_PATH)")
    p.add_argument("--strict", action="store_true",
                   help="an unfed input (no connection feeds it, the scenario sets no value for it) is an error, "
                        "not a warning")


def overrides(args) -> dict:
    """Keyword arguments for :func:`armcosim.run_scenario` from the parsed override options."""
    sets = {}
    problems = []
    for text in args.set or ():
        if "=" not in text or text.startswith("="):
            problems.append(f"--set {text!r}: expected COMP.VAR=VALUE, e.g. --set plant.m_b=3.0")
            continue
        key, value = text.split("=", 1)
        sets[key.strip()] = parse_override_value(value.strip())
    if problems:
        raise ScenarioError(args.scenario, problems)
    return {"stop": args.stop, "step": args.step, "algorithm": args.algorithm, "set": sets or None,
            "fmu_path": args.fmu_path, "strict": bool(getattr(args, "strict", False))}
