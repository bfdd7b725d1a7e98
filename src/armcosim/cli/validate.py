"""``armcosim validate SCENARIO``: every check, no FMU instantiated; exit 0 (OK) or 2 (problems)."""
from __future__ import annotations

from .options import add_override_arguments, overrides


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("validate", help="check a scenario against its FMUs without running it",
                              description="Check a scenario file and its FMUs' modelDescriptions (nothing is "
                                          "instantiated). Prints OK or every problem; exit code 0 or 2. Inputs that no connection feeds and the "
                                          "scenario sets no value for are warnings (errors with --strict).")
    p.add_argument("scenario", help="scenario .toml (or .ssp) file")
    add_override_arguments(p)


def run(args) -> int:
    from ..master import check_scenario

    system = check_scenario(args.scenario, **overrides(args))
    sc = system.scenario
    exp = sc.experiment
    mult = {c.name: c.step_multiple for c in system.components if c.step_multiple > 1}
    parts = [f"{len(system.components)} components ({', '.join(c.name for c in system.components)})",
             f"{len(sc.connections)} connections ({len(system.links) + len(system.string_links)} scalar"
             + (f", {len(system.parameter_links)} parameter to parameter" if system.parameter_links else "") + ")",
             f"{exp.algorithm}, t = {exp.start:g} .. {exp.stop:g} s, step {exp.step:g} s ({exp.n_steps} steps)",
             f"{len(system.events)} event{'s' if len(system.events) != 1 else ''}",
             f"{len(system.columns)} recorded columns"]
    if mult:
        parts.append("step multiples " + ", ".join(f"{k}={v}" for k, v in mult.items()))
    print(f"OK: {sc.path.name}: " + "; ".join(parts))
    if system.warnings:
        n, u = len(system.warnings), len(system.unfed)
        unfed = f", {u} of them unfed input{'s' if u > 1 else ''} (--strict makes those errors)" if u else ""
        print(f"{n} warning{'s' if n > 1 else ''} (on stderr){unfed}")
    return 0
