"""``armcosim analyze``: gain design, SPR/KYP report, Appendix-1 Γ and the SPR map.

::

    armcosim analyze gains --kp KP --kv KV [--psi PSI] [--tx TX] [--scenario S] [--json] [--plots DIR]
    armcosim analyze sweep --kp-range a:b:n=N --kv-range a:b:n=N [--psi-rule eq29|fixed:VALUE] --out map.png

Per-joint values may be given as ``225`` (both joints) or ``225,200``. Exit codes: 0 the gain
set is a valid SPR design (``gains``) / the map was written (``sweep``); 1 the gain set fails
(the report says why and where); 2 invalid input (the message says which option and what
was expected). No tracebacks unless ``--debug`` is given to ``armcosim``.

Also runnable as ``python3 -m armcosim.papers.fotouhi1999.analysis.cli gains ...``.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["add_parser", "main", "run"]

EXIT_OK, EXIT_FAILED, EXIT_INVALID = 0, 1, 2
DEFAULT_SCENARIO = Path("scenarios") / "fotouhi_case1.toml"
#: Largest gain magnitude accepted (kp**2, kv**4 and their products must stay finite in float64).
MAX_GAIN = 1e10


def _pair(text: str) -> tuple[float, ...]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in (1, 2):
        raise argparse.ArgumentTypeError(f"expected one value or two comma-separated values (one per joint), got {text!r}")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers like 225 or 225,200, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    if any(abs(v) > MAX_GAIN for v in vals):
        raise argparse.ArgumentTypeError(f"expected gains of magnitude <= {MAX_GAIN:g} (the SPR and Lyapunov "
                                         f"computations square them in float64), got {text!r}")
    return vals


def _range(text: str) -> np.ndarray:
    """A gain grid in the one grid syntax of armcosim (:data:`armcosim.sweep.design.GRID_FORMS`):
    ``a:b:n=N`` (N points) or ``a:b:step=S``; the bare ``a:b:c`` is refused here, since this
    command used to read it as a count."""
    from ....sweep.design import parse_grid

    problems: list[str] = []
    values = parse_grid(text, "grid", problems, bare_step=False)
    if problems:
        raise argparse.ArgumentTypeError(problems[0].removeprefix("grid: "))
    if len(values) > 1 and not all(b > a for a, b in zip(values, values[1:])):
        raise argparse.ArgumentTypeError(f"expected an increasing grid (a < b), got {text!r}")
    return np.asarray(values, dtype=float)


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a time in s, got {text!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise argparse.ArgumentTypeError(f"expected a time > 0 s, got {text!r}")
    return v


def _configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="analyze_command", metavar="{gains,sweep}")
    sub.required = True
    g = sub.add_parser("gains", help="design report, SPR/KYP check, error dynamics, Appendix-1 Gamma",
                       description="Gain design of Fotouhi 1999 section 3.3: psi (29), Omega (30), R (26), "
                                   "checks of (19) and (21), SPR of G(s) with ispassive and KYP cross-checks, "
                                   "error-dynamics eigenvalues; with --tx the Gamma estimate of eq. (41).")
    g.add_argument("--kp", type=_pair, required=True, metavar="KP", help="position gain(s), 1/s^2: 225 or 225,200")
    g.add_argument("--kv", type=_pair, required=True, metavar="KV", help="velocity gain(s), 1/s: 30 or 30,25")
    g.add_argument("--psi", type=_pair, default=None, metavar="PSI",
                   help="filtered-error gain(s), 1/s (default eq. (29): kv/(1+kp); 0 for a joint means eq. (29))")
    g.add_argument("--tx", type=_positive, default=None, metavar="TX",
                   help="identification time t_x (s) for the Gamma estimate of Appendix 1, eq. (41)")
    g.add_argument("--scenario", type=Path, default=None, metavar="S",
                   help=f"scenario whose initial state gives U0 for --tx (default {DEFAULT_SCENARIO})")
    g.add_argument("--match", choices=("ef", "position"), default="ef",
                   help="how eq. (41) is reduced to diagonal gamma_i (see armcosim.papers.fotouhi1999.analysis.appendix1)")
    g.add_argument("--fmu-path", type=Path, default=None, help="folder with the FMUs (for scenario defaults)")
    g.add_argument("--json", action="store_true", help="print the report as JSON")
    g.add_argument("--plots", type=Path, default=None, metavar="DIR", help="write bode.png and nyquist.png here")
    g.add_argument("--no-solvers", action="store_true", help="skip the cvxopt cross-checks (ispassive, KYP SDP)")
    from ....sweep.design import GRID_FORMS

    s = sub.add_parser("sweep", help="map of where the design is SPR over a kp-kv grid (PNG)",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Analytic SPR verdict and margin of G(s) on a kp x kv grid, as a PNG.\n\n"
                                   "Grids (the syntax of armcosim sweep --vary, docs/scenario-format.md):\n"
                                   + "".join(f"  {f}\n" for f in GRID_FORMS[:2]) +
                                   "The bare a:b:c is refused here: this command used to read it as c points\n"
                                   "(armcosim sweep reads it as a step); write a:b:n=c or a:b:step=c.\n"
                                   "E.g. --kp-range 25:900:n=36 --kv-range 5:60:n=23.")
    s.add_argument("--kp-range", type=_range, required=True, metavar="a:b:n=N",
                   help="kp grid, 1/s^2 (a:b:n=N or a:b:step=S)")
    s.add_argument("--kv-range", type=_range, required=True, metavar="a:b:n=N",
                   help="kv grid, 1/s (a:b:n=N or a:b:step=S)")
    s.add_argument("--psi-rule", default="eq29", metavar="eq29|fixed:VALUE", help="psi at each point (default eq29)")
    s.add_argument("--out", type=Path, required=True, metavar="map.png", help="PNG to write")
    s.add_argument("--json", action="store_true", help="print the map summary and grid as JSON")


def add_parser(subparsers: "argparse._SubParsersAction") -> argparse.ArgumentParser:
    """Add ``analyze`` (with ``gains`` and ``sweep``) to an argparse subparsers object."""
    p = subparsers.add_parser("analyze", help="linear analysis: gains, SPR/KYP, Appendix-1 Gamma, SPR map",
                              description=__doc__.split("\n\n")[0].replace("``", "'"))
    _configure(p)
    return p


def _clean(obj):
    """Make a report dictionary strict JSON (inf/nan as strings, numpy scalars as Python)."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _err(args, message: str) -> int:
    print(f"armcosim analyze {getattr(args, 'analyze_command', '')}: error: {message}".replace("  ", " "),
          file=sys.stderr)
    return EXIT_INVALID


def _run_gains(args) -> int:
    from .gains import design_report
    from .linearize import error_dynamics
    from .spr import spr_report

    kp, kv = args.kp, args.kv
    psi = args.psi
    solvers = not args.no_solvers
    try:
        design = design_report(kp, kv, psi=psi)
        spr = spr_report(kp, kv, psi=psi, ispassive=solvers, kyp=solvers)
        dyn = error_dynamics(kp, kv, psi=psi)
    except ValueError as exc:
        return _err(args, str(exc))
    out = {"design": design.to_dict(), "spr": spr.to_dict(), "error_dynamics": dyn.to_dict()}
    text = [design.format(), spr.format(), dyn.format()]
    if args.tx is not None:
        from .appendix1 import gamma_for_scenario
        scenario = args.scenario if args.scenario is not None else DEFAULT_SCENARIO
        if not scenario.is_file():
            return _err(args, f"--scenario: file {str(scenario)!r} not found (needed for --tx)")
        try:
            est = gamma_for_scenario(scenario, args.tx, kp=kp, kv=kv, psi=psi, fmu_path=args.fmu_path,
                                     match=args.match)
        except (ValueError, FileNotFoundError, KeyError, OSError) as exc:
            return _err(args, f"--scenario {scenario}: {exc}")
        except np.linalg.LinAlgError as exc:
            return _err(args, f"--scenario {scenario}: estimated inertia at t = 0 is singular ({exc})")
        out["appendix1"] = est.to_dict()
        text.append(est.format())
    if args.plots is not None:
        from .plots import bode_png, nyquist_png
        try:
            args.plots.mkdir(parents=True, exist_ok=True)
            files = [str(bode_png(args.plots / "bode.png", kp, kv, psi=psi)),
                     str(nyquist_png(args.plots / "nyquist.png", kp, kv, psi=psi))]
        except OSError as exc:
            return _err(args, f"--plots {args.plots}: {exc}")
        out["plots"] = files
        text.append("plots: " + ", ".join(files))
    ok = design.valid and spr.spr
    if solvers and not spr.checks_agree:
        text.append("WARNING: the numerical cross-checks (ispassive, KYP SDP) disagree with the analytic verdict")
    if args.json:
        print(json.dumps(_clean(out), indent=2))
    else:
        print("\n\n".join(text))
        if not ok:
            print("\nresult: the gain set is not a valid SPR design (reasons above)")
    return EXIT_OK if ok else EXIT_FAILED


def _run_sweep(args) -> int:
    from .plots import spr_map, spr_map_png
    try:
        smap = spr_map(args.kp_range, args.kv_range, psi_rule=args.psi_rule)
    except ValueError as exc:
        return _err(args, f"--{exc}")
    try:
        if args.out.parent and not args.out.parent.exists():
            args.out.parent.mkdir(parents=True, exist_ok=True)
        spr_map_png(args.out, smap)
    except OSError as exc:
        return _err(args, f"--out {args.out}: {exc}")
    if args.json:
        d = smap.to_dict()
        d["png"] = str(args.out)
        print(json.dumps(_clean(d), indent=2))
    else:
        print(smap.format())
        print(f"map: {args.out}")
    return EXIT_OK


def run(args: argparse.Namespace) -> int:
    """Run ``armcosim analyze gains|sweep`` for parsed arguments; returns the exit code."""
    if args.analyze_command == "gains":
        return _run_gains(args)
    if args.analyze_command == "sweep":
        return _run_sweep(args)
    return _err(args, f"unknown analyze command {args.analyze_command!r}; expected gains or sweep")


def main(argv: Sequence[str] | None = None) -> int:
    """``python3 -m armcosim.papers.fotouhi1999.analysis.cli``: the ``analyze`` command on its own."""
    parser = argparse.ArgumentParser(prog="armcosim analyze", description=__doc__.split("\n\n")[0])
    _configure(parser)
    args = parser.parse_args(argv)
    return run(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
