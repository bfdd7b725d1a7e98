"""``armcosim export-ssp SCENARIO -o OUT.ssp``: a scenario as an SSP 1.0 archive with its FMUs."""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ScenarioError
from ..master.ssp_export import export_ssp

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    """Register ``export-ssp`` on an ``argparse`` subparsers object."""
    p = subparsers.add_parser("export-ssp", help="write a scenario as an SSP 1.0 archive with its FMUs",
                              description="Write SCENARIO as an SSP 1.0 archive (SystemStructure.ssd, "
                                          "parameter sets, the FMUs under resources/).")
    p.add_argument("scenario", type=Path, help="scenario .toml (or .ssp) file")
    p.add_argument("-o", "--output", type=Path, required=True, help="the .ssp file to write")
    p.add_argument("--fmu-path", action="append", type=Path, default=None, metavar="DIR",
                   help="extra folder to look for FMUs in (repeatable)")
    p.add_argument("--ssv", action="store_true", help="parameters in resources/<component>.ssv files")
    p.add_argument("--omsimulator", action="store_true",
                   help="(the default now; kept so older commands run) the org.openmodelica fixed-step master "
                        "annotation OMSimulator needs")
    p.add_argument("--no-omsimulator", action="store_true",
                   help="leave out the org.openmodelica annotation (OMSimulator then cannot load the SSP)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """``armcosim export-ssp``: 0 on success, 2 with the problems on stderr otherwise."""
    try:
        out = export_ssp(args.scenario, args.output, fmu_path=args.fmu_path, ssv=args.ssv,
                         omsimulator=not args.no_omsimulator)
    except ScenarioError as exc:
        print(exc, file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0
