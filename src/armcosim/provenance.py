"""What ``run.json`` records so a run can be rerun: the scenario text, resolved parameters,
argv, versions, git commit, platform, units per column.

:func:`run_record` is called from the one function that assembles ``run.json``
(``Execution._metadata``); :func:`rerun_scenario` turns a ``run.json`` back into a
:class:`~armcosim.scenario.Scenario` (``armcosim run RUN/run.json``).
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

__all__ = ["git_state", "library_versions", "resolved_parameters", "rerun_scenario", "run_record", "scenario_text",
           "units"]

#: Distributions whose versions a run records (looked up in the installed metadata, never imported).
LIBRARIES = ("armcosim", "numpy", "scipy", "fmpy", "pythonfmu", "control", "matplotlib")

#: The ``run.json`` ``rerun`` block's format, for readers.
RERUN_FORMAT = 1


@functools.lru_cache(maxsize=1)
def library_versions() -> dict[str, str]:
    """``{distribution: version}`` (``"not installed"`` where missing)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in LIBRARIES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


@functools.lru_cache(maxsize=1)
def git_state() -> dict[str, Any]:
    """The git commit of the armcosim checkout this package runs from, and whether the
    checkout has uncommitted changes to tracked files (``dirty``).  ``commit`` is ``None``
    for an installed (non-checkout) package or without git."""
    src = Path(__file__).resolve().parent
    try:
        top = subprocess.run(["git", "-C", str(src), "rev-parse", "--show-toplevel", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        if top.returncode != 0:
            return {"commit": None, "dirty": None, "checkout": None}
        root, commit = top.stdout.split()[:2]
        st = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                            capture_output=True, text=True, timeout=10)
        return {"commit": commit, "dirty": bool(st.stdout.strip()) if st.returncode == 0 else None,
                "checkout": root}
    except (OSError, subprocess.SubprocessError, ValueError):
        return {"commit": None, "dirty": None, "checkout": None}


def platform_info() -> dict[str, str]:
    return {"system": platform.system(), "release": platform.release(), "machine": platform.machine(),
            "platform": platform.platform(), "python": sys.version.split()[0],
            "implementation": platform.python_implementation(), "byteorder": sys.byteorder}


def scenario_text(scenario) -> str:
    """The TOML text of the scenario as it ran, before overrides: the text it was read from,
    else the document written out (a scenario whose connections were changed in Python, an SSP)."""
    text = getattr(scenario, "text", None)
    if text:
        return text
    from .scenario.edit import scenario_document, toml_dumps
    try:
        return toml_dumps(scenario_document(scenario))     # plain dicts and lists, str keys
    except Exception:  # noqa: BLE001 - the record is informative; a rerun then says it has no text
        return ""


def _start(var) -> Any:
    text = var.start
    if text is None:
        return None
    if var.type == "Boolean":
        return str(text).lower() in ("true", "1")
    if var.type in ("Integer", "Enumeration") or var.type.startswith(("Int", "UInt")):
        try:
            return int(text)
        except ValueError:
            return text
    if var.type in ("Real", "Float64", "Float32"):
        try:
            return float(text)
        except ValueError:
            return text
    return text


def resolved_parameters(system) -> dict[str, dict[str, Any]]:
    """Per component: every parameter (and every other variable the scenario sets) with the
    value it starts with: the scenario's or override's value, else the modelDescription's start."""
    out: dict[str, dict[str, Any]] = {}
    for info in system.components:
        given = {var.name: value for var, value, _ in info.start_values}
        vals = {}
        for name, var in info.variables.items():
            if name in given:
                vals[name] = given[name]
            elif var.causality in ("parameter", "structuralParameter"):
                vals[name] = _start(var)
        out[info.name] = vals
    return out


def units(system) -> dict[str, str]:
    """``{column: unit}`` for the recorded columns (``""`` where the FMU declares none)."""
    out = {"time": "s"}
    for comp, var in (*system.columns, *getattr(system, "string_columns", ())):
        v = system.component(comp).variables.get(var)
        out[f"{comp}.{var}"] = (v.unit or "") if v is not None else ""
    return out


def run_record(system) -> dict[str, Any]:
    """The ``run.json`` keys that make a run rerunnable and say where it came from."""
    sc = system.scenario
    return {
        "rerun": {"format": RERUN_FORMAT, "scenario_text": scenario_text(sc), "scenario_path": str(sc.path)},
        "parameters": resolved_parameters(system),
        "units": units(system),
        "argv": list(sys.argv),
        "cwd": os.getcwd(),
        "git": git_state(),
        "platform": platform_info(),
    }


# --------------------------------------------------------------------------- rerun


def rerun_scenario(run_json: str | os.PathLike):
    """The scenario a ``run.json`` recorded, with its overrides, bound to the very FMU files
    it ran (checked by hash).

    Raises
    ------
    ScenarioError
        Not a run.json of a rerunnable run (no ``rerun`` block: written before armcosim
        recorded it), or an FMU is missing or differs from the one that ran.
    """
    from .errors import ScenarioError
    from .scenario.edit import load_scenario_text

    p = Path(run_json)
    try:
        meta = json.loads(p.read_text())
    except OSError as e:
        raise ScenarioError(str(p), [f"cannot read the file: {e.strerror or e}"]) from None
    except ValueError as e:
        raise ScenarioError(str(p), [f"not valid JSON ({e})"]) from None
    rer = meta.get("rerun") if isinstance(meta, dict) else None
    if not isinstance(rer, dict) or not rer.get("scenario_text"):
        raise ScenarioError(str(p), ["has no scenario text (key 'rerun'): it was written by an armcosim that did "
                                     "not record one; rerun the scenario file instead"])
    comps = meta.get("components") or {}
    problems = []
    fmus: dict[str, str] = {}
    for name, c in comps.items():
        f = Path(str(c.get("fmu", "")))
        if not f.is_file():
            problems.append(f"component '{name}': the FMU that ran, {f}, no longer exists")
            continue
        sha = hashlib.sha256(f.read_bytes()).hexdigest()
        if sha != c.get("sha256"):
            problems.append(f"component '{name}': {f} has changed since the run (sha256 {sha[:12]}..., the run "
                            f"used {str(c.get('sha256'))[:12]}...): rebuild it from the recorded commit "
                            f"{(meta.get('git') or {}).get('commit')} or rerun the scenario file")
            continue
        fmus[name] = str(f)
    if problems:
        raise ScenarioError(str(p), problems)
    ov = dict(meta.get("overrides") or {})
    return load_scenario_text(rer["scenario_text"], path=Path(rer.get("scenario_path") or p), fmus=fmus,
                              stop=ov.get("stop"), step=ov.get("step"), algorithm=ov.get("algorithm"),
                              set=ov.get("set"), fmu_path=ov.get("fmu_path"), origin=str(p))
