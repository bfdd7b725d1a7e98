"""The FMI Cross-Check, run by our master: folders of ``Model.fmu``, ``Model_ref.opt``, ``Model_in.csv``,
``Model_ref.csv`` (the layout of https://github.com/modelica/fmi-cross-check), each FMU run alone and judged
with fmpy's rule.

For each folder: the options file gives ``StartTime``, ``StopTime``, ``StepSize`` (the communication step;
0: the FMU's ``DefaultExperiment``, else 500 steps) and ``RelTol`` (the model-exchange solver's tolerance),
read with ``fmpy.util.read_ref_opt_file``; the input file, when there is one, drives the FMU's inputs
(:mod:`armcosim.scenario.signal_table`, linear as the Cross-Check's own runner does); every column of the
reference result is recorded. A folder below one named ``me`` runs the FMU as model exchange, below ``cs``
as co-simulation (the Cross-Check's ``fmus/2.0/cs/...``), else as what it offers first.

The verdict is ``fmpy.util.validate_result``: for every reference signal, the fraction of our samples
outside a band around the reference (``fmpy.util.validate_signal``: 1000 samples, 20 wide, 10 % of the
signal's range high); a model passes when no sample of any signal is outside, as fmpy's cross-check
reports "100 %".
"""
from __future__ import annotations

import os
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["CrossCheck", "find_models", "run_all", "run_model"]


@dataclass(frozen=True)
class CrossCheck:
    """One model's outcome: ``passed``, the worst fraction of samples out of the band (``rel_out``) and
    its signal, the interface it ran as, the wall time, and ``error`` when it did not run."""

    model: str
    folder: Path
    interface: str
    passed: bool
    rel_out: float
    worst: str | None
    signals: int
    wall_s: float
    error: str | None = None

    def line(self) -> str:
        if self.error is not None:
            return f"FAIL  {self.folder}: {self.model} ({self.interface}) did not run: {self.error}"
        verdict = "PASS" if self.passed else "FAIL"
        worst = "" if self.passed else f"; {self.worst}: {100 * self.rel_out:.1f} % of its samples outside"
        return (f"{verdict}  {self.folder}: {self.model} ({self.interface}), {self.signals} signal"
                f"{'s' if self.signals != 1 else ''} within fmpy's band{worst} ({self.wall_s:.2f} s)")


def find_models(roots: list[Path]) -> list[Path]:
    """Every ``X.fmu`` below ``roots`` with an ``X_ref.opt`` and an ``X_ref.csv`` beside it, sorted."""
    found = []
    for root in roots:
        root = Path(root)
        candidates = [root] if root.suffix == ".fmu" else sorted(root.rglob("*.fmu"))
        for fmu in candidates:
            stem = fmu.with_suffix("")
            if Path(f"{stem}_ref.opt").is_file() and Path(f"{stem}_ref.csv").is_file():
                found.append(fmu)
    return found


def _interface(fmu: Path) -> str | None:
    parts = {p.lower() for p in fmu.parent.parts}
    if "me" in parts:
        return "model-exchange"
    if "cs" in parts:
        return "co-simulation"
    return None


def run_model(fmu: Path) -> CrossCheck:
    """Run ``fmu`` as its cross-check folder says and judge it against ``X_ref.csv``."""
    from fmpy import read_model_description
    from fmpy.util import read_csv, read_ref_opt_file, validate_result

    from .api import load_scenario_text, run_scenario, with_inputs
    from .errors import ArmCosimError

    fmu = Path(fmu).absolute()
    stem = fmu.with_suffix("")
    model = fmu.stem
    interface = _interface(fmu)
    wall0 = _time.perf_counter()

    def failed(why: str, shown: str | None = None) -> CrossCheck:
        return CrossCheck(model, fmu.parent, shown or interface or "as offered", False, 1.0, None, 0,
                          _time.perf_counter() - wall0, why)
    try:
        opts = read_ref_opt_file(f"{stem}_ref.opt")
        reference = read_csv(f"{stem}_ref.csv")
    except Exception as e:  # noqa: BLE001 - fmpy raises bare Exceptions for malformed files
        return failed(f"cannot read {model}_ref.opt / {model}_ref.csv: {e}")
    start, stop, step = opts["StartTime"], opts["StopTime"], opts["StepSize"]
    if not step:
        de = read_model_description(str(fmu), validate=False).defaultExperiment
        step = float(de.stepSize) if de is not None and de.stepSize else (stop - start) / 500
    name = "m"
    comp: dict = {"fmu": fmu.name}
    if interface:
        comp["interface"] = interface
    if interface == "model-exchange":
        comp["solver"] = {"rtol": float(opts["RelTol"])}
    outputs = list(reference.dtype.names[1:])
    doc = {"experiment": {"start": float(start), "stop": float(stop), "step": float(step)},
           "components": {name: comp}, "output": {"variables": [f"{name}.{v}" for v in outputs]}}
    in_csv = Path(f"{stem}_in.csv")
    try:
        sc = load_scenario_text(document=doc, path=fmu.parent / f"{model}.toml", check=not in_csv.is_file())
        if in_csv.is_file():
            sc = with_inputs(sc, {name: in_csv})
        result = run_scenario(sc, progress=False)
    except ArmCosimError as e:
        return failed(str(e).replace("\n", " "))
    data = result.data
    ours = np.empty(len(data), dtype=[("time", float)] + [(v, float) for v in outputs])
    ours["time"] = data["time"]
    for v in outputs:
        if f"{name}.{v}" not in data.dtype.names:
            return failed(f"{model}_ref.csv column {v!r} is not a recorded scalar (an array of FMI 3.0 is "
                          f"recorded element by element, {v}[1], ...)")
        ours[v] = data[f"{name}.{v}"]
    worst, rel_out = None, 0.0
    for v in outputs:            # fmpy's validate_result, signal by signal, to name the worst one
        r = validate_result(ours[["time", v]], reference[[reference.dtype.names[0], v]])
        if r > rel_out or worst is None:
            worst, rel_out = v, max(rel_out, r)
    return CrossCheck(model, fmu.parent, interface or "as offered", rel_out <= 0, float(rel_out), worst,
                      len(outputs), _time.perf_counter() - wall0)


def run_all(roots: list[str | os.PathLike]) -> list[CrossCheck]:
    """:func:`run_model` for every model :func:`find_models` finds below ``roots``."""
    return [run_model(f) for f in find_models([Path(r) for r in roots])]
