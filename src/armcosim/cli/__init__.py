"""The ``armcosim`` command line.

Subcommands are modules listed in :data:`COMMANDS`; each module has
``add_parser(subparsers)`` (which adds its subparser) and ``run(args) -> int``.
A module that cannot be imported still gets a subcommand, which says it is not
available and why.  Errors: without ``--debug``, an
:class:`~armcosim.errors.ArmCosimError` prints its message to stderr, no
traceback; exit code 2 for invalid input (scenario, overrides, usage), 1 for a
failed run (also a write error during the run), ``128 + signal`` for a command stopped by
SIGINT, SIGTERM, SIGHUP or SIGQUIT (130, 143, 129, 131; :mod:`armcosim.signals`), with one line,
at any moment of the command.  ``--debug`` (anywhere on the line) shows tracebacks and debug logs.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys
import warnings
from collections.abc import Sequence

from ..papers import commands as paper_commands

__all__ = ["COMMANDS", "build_parser", "main"]

#: ``(subcommand, module)``; add a line to add a subcommand (the papers add theirs:
#: :func:`armcosim.papers.commands`).
COMMANDS: list[tuple[str, str]] = [
    ("run", "armcosim.cli.run"),
    ("validate", "armcosim.cli.validate"),
    ("inspect", "armcosim.cli.inspect"),
    ("plot", "armcosim.cli.plot"),
    ("sweep", "armcosim.cli.sweep"),
    ("host-env", "armcosim.cli.host_env"),
    ("export-ssp", "armcosim.cli.export_ssp"),
    ("crosscheck", "armcosim.cli.crosscheck"),
]

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Unavailable:
    """Stand-in for a subcommand whose module cannot be imported."""

    def __init__(self, name: str, module: str, reason: str):
        self.name, self.module, self.reason = name, module, reason

    def add_parser(self, subparsers) -> None:
        p = subparsers.add_parser(self.name, help=f"(not available: {self.module} cannot be imported)",
                                  add_help=False)
        p.add_argument("rest", nargs=argparse.REMAINDER)

    def run(self, args) -> int:
        print(f"armcosim {self.name}: not available: module {self.module} cannot be imported ({self.reason})",
              file=sys.stderr)
        return EXIT_FAILED


def _load(name: str, module: str):
    try:
        mod = importlib.import_module(module)
    except ImportError as e:
        return _Unavailable(name, module, f"{type(e).__name__}: {e}")
    if not (hasattr(mod, "add_parser") and hasattr(mod, "run")):
        return _Unavailable(name, module, "it has no add_parser(subparsers) and run(args)")
    return mod


#: One line of help per subcommand, so that ``armcosim --help`` imports none of their modules
#: (a command's own module is imported only when it runs, or for ``armcosim CMD --help``).
HELP: dict[str, str] = {
    "run": "run a scenario (or rerun a run from its run.json)",
    "validate": "check a scenario against its FMUs without running it",
    "inspect": "list an FMU's variables and output dependencies",
    "plot": "write figures of runs (the paper's, or chosen signals of several runs overlaid), of a sweep folder, "
            "or one interactive HTML file",
    "sweep": "run a scenario over a grid / random design, on a process pool or dask",
    "host-env": "print the environment a non-Python host needs for pythonfmu FMUs",
    "export-ssp": "write a scenario as an SSP 1.0 archive with its FMUs",
    "crosscheck": "run FMUs in the FMI Cross-Check layout and judge them with fmpy's rule",
    "analyze": "linear analysis: gains, SPR/KYP, Appendix-1 Gamma, SPR map",
}

_ALL = object()


def build_parser(commands: Sequence[tuple[str, str]] | None = None, *,
                 load: Sequence[str] | object = _ALL) -> tuple[argparse.ArgumentParser, dict]:
    """The top-level parser and ``{subcommand: module}``.

    ``load``: the subcommands whose modules are imported and whose parsers are built (default:
    all); every other subcommand gets a stub (its line of :data:`HELP`) and no module.
    """
    parser = argparse.ArgumentParser(
        prog="armcosim", description="FMI 2.0 and 3.0 co-simulation (and master-integrated model exchange) of adaptive robot-arm control.",
        epilog="--debug anywhere on the command line shows tracebacks and debug logging. "
               "'armcosim COMMAND --help' describes a command.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    modules = {}
    if commands is None:
        commands = COMMANDS + paper_commands()
    for name, module in commands:
        if load is not _ALL and name not in load:
            p = sub.add_parser(name, help=HELP.get(name, f"see 'armcosim {name} --help'"), add_help=False)
            p.add_argument("rest", nargs=argparse.REMAINDER)
            modules[name] = None
            continue
        mod = _load(name, module)
        before = set(sub.choices)
        mod.add_parser(sub)
        added = set(sub.choices) - before
        for n in added or {name}:
            modules[n] = mod
    return parser, modules


def _command_of(argv: Sequence[str]) -> str | None:
    """The subcommand named on a command line (the first word that is not an option)."""
    return next((a for a in argv if not a.startswith("-")), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``armcosim``; returns the exit code.

    SIGINT, SIGTERM, SIGHUP and SIGQUIT end the command with one line and ``128 + signal``
    at any moment (:func:`armcosim.signals.command_signals`); as the program
    (``argv`` None) the signals are ignored once the command is done, while the process
    exits; called with an ``argv`` the handlers found are restored.
    """
    from ..signals import command_signals

    program = argv is None
    argv = list(sys.argv[1:] if argv is None else argv)
    with command_signals(ignore_after=program):
        return _main(argv)


def _main(argv: list[str]) -> int:
    from ..errors import ArmCosimError

    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    logging.basicConfig(level=logging.DEBUG if debug else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not debug:
        # an FMU's error/fatal log lines are quoted in the one error message the run ends
        # with; printing them as they arrive too would say everything twice
        for handler in logging.getLogger().handlers:
            handler.addFilter(lambda r: not (r.name.startswith("armcosim.fmu") and r.levelno >= logging.ERROR))
    parser, modules = build_parser(load=[c for c in [_command_of(argv)] if c])
    args = parser.parse_args(argv)
    args.debug = debug
    mod = modules[args.command]
    try:
        with warnings.catch_warnings():
            _show_warnings_as_lines(args.command)
            return int(mod.run(args) or 0)
    except ArmCosimError as e:
        if debug:
            raise
        print(f"armcosim {args.command}: error: {e}", file=sys.stderr)
        invalid = isinstance(e, ValueError) and not getattr(e, "during_run", False)
        return EXIT_INVALID if invalid else EXIT_FAILED
    except KeyboardInterrupt as e:
        if debug:
            raise
        from ..signals import exit_code_for, signal_name
        print(f"armcosim {args.command}: {e or 'interrupted by ' + signal_name(exit_code_for(e) - 128)}",
              file=sys.stderr)
        return exit_code_for(e)
    except BrokenPipeError:
        # the reader of our output went away (``armcosim run ... | head``): not an error of ours
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as e:
        # a user's path or the temporary folder that a check of ours did not turn into one line yet
        if debug:
            raise
        import errno

        from ..outputs import os_reason
        where = f"{e.filename}: " if e.filename else ""
        print(f"armcosim {args.command}: error: {where}{os_reason(e)}", file=sys.stderr)
        unusable = {errno.ENAMETOOLONG, errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.EACCES, errno.EPERM,
                    errno.ELOOP}
        return EXIT_INVALID if e.errno in unusable else EXIT_FAILED


def _show_warnings_as_lines(command: str) -> None:
    """Inside a ``warnings.catch_warnings()`` block: every ScenarioWarning (also a repeated
    one) printed as ``armcosim COMMAND: warning: ...`` on stderr, without file and line."""
    import warnings

    from ..errors import ScenarioWarning

    original = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, ScenarioWarning):
            print(f"armcosim {command}: warning: {message}", file=sys.stderr)
        else:
            original(message, category, filename, lineno, file, line)
    warnings.simplefilter("always", ScenarioWarning)
    warnings.showwarning = show


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
