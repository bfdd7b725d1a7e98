"""``armcosim host-env``: the environment a non-Python host needs to run our pythonfmu FMUs."""
from __future__ import annotations

import argparse
import sys

from ..master.fmi import hostenv
from ..master.fmi.hostenv import HostEnvError, ecos_environment, format_environment, host_environment

__all__ = ["add_parser", "run"]


def _configure(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--format", choices=("sh", "json"), default="sh",
                   help="sh: export lines for eval (default); json: an object")
    p.add_argument("--ecos", action="store_true",
                   help="also LD_LIBRARY_PATH (libtbb.so.12 of the tbb wheel) and PATH (an executable copy "
                        "of ecospy's ecos binary), for the ecos command line; needs the 'hosts' extra")
    p.set_defaults(func=run)
    return p


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``host-env`` on an ``argparse`` subparsers object."""
    return _configure(subparsers.add_parser(
        "host-env", help="print the environment a non-Python host needs for pythonfmu FMUs",
        description=hostenv.__doc__.split("\n\n")[0].replace("``", "'")))


def run(args: argparse.Namespace) -> int:
    """Print the environment; 1 (with the reason on stderr) if there is none."""
    try:
        env = host_environment()
        if getattr(args, "ecos", False):
            full = ecos_environment()
            env.update({k: full[k] for k in ("LD_LIBRARY_PATH", "PATH")})
    except HostEnvError as exc:
        print(f"armcosim host-env: {exc}", file=sys.stderr)
        return 1
    sys.stdout.write(format_environment(env, fmt=args.format))
    return 0
