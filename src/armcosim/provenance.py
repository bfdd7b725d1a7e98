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
        "rerun": {"format": RERUN_FORMAT, "scenario_text": scenario_text(sc), "scenario_path": str(sc.path),
                  **({"ssp": {**sc.archive, "members": dict(sc.archive["members"])}}
                     if getattr(sc, "archive", None) else {})},
        "parameters": resolved_parameters(system),
        "units": units(system),
        "argv": list(sys.argv),
        "cwd": os.getcwd(),
        "git": git_state(),
        "platform": platform_info(),
    }


# --------------------------------------------------------------------------- rerun


#: The largest ``run.json`` a rerun reads (one holds a scenario text and a few tables).
MAX_RUN_JSON_BYTES = 16 << 20


def rerun_scenario(run_json: str | os.PathLike):
    """The scenario a ``run.json`` recorded, with its overrides, bound to the very FMU files
    it ran (checked by hash).

    A rerun never loads a file it did not check in the same read (issue 26):

    - the ``run.json`` is read as a regular file of at most :data:`MAX_RUN_JSON_BYTES`
      (never a FIFO or a device);
    - every component of the recorded scenario text must have its FMU and SHA-256 in the
      record (a record that lists none pins nothing and is refused);
    - an FMU of a scenario file's run is used where it lay, if no other user can replace it
      (:func:`armcosim.safeio.unsafe_location`: it and its folders owned by root or you, not
      writable by others) and its SHA-256 is the recorded one; the master then hashes the
      bytes it extracts again (``master/fmi/cache.py``);
    - an SSP's run records the SSP (path, SHA-256, the member of each component): the SSP is
      copied into a new private folder (0700) while it is hashed, and the members are
      extracted from that copy, so what is checked is what is loaded.

    Raises
    ------
    ScenarioError
        Not a run.json of a rerunnable run (no ``rerun`` block: written before armcosim
        recorded it), or an FMU is missing, differs from the one that ran, or lies where
        another user could replace it.
    """
    from .errors import ScenarioError
    from .scenario.edit import load_scenario_text

    p = Path(run_json)
    meta = _read_run_json(p)
    rer = meta.get("rerun")
    if not isinstance(rer, dict) or not isinstance(rer.get("scenario_text"), str) or not rer["scenario_text"]:
        raise ScenarioError(str(p), ["has no scenario text (key 'rerun'): it was written by an armcosim that did "
                                     "not record one; rerun the scenario file instead"])
    comps = meta.get("components")
    if not isinstance(comps, dict) or not all(isinstance(c, dict) for c in comps.values()):
        raise ScenarioError(str(p), ["'components': expected a table of {fmu, sha256} per component, got "
                                     f"{type(comps).__name__}; without it the FMUs that ran are not known"])
    problems = _components_match(rer["scenario_text"], comps)
    archive = None
    if not problems and isinstance(rer.get("ssp"), dict):
        fmus, archive = _ssp_fmus(p, rer["ssp"], comps, problems)
    elif not problems:
        fmus = _pinned_fmus(meta, comps, problems)
    if problems:
        raise ScenarioError(str(p), problems)
    ov = _recorded_overrides(p, meta)
    sc = load_scenario_text(rer["scenario_text"], path=Path(str(rer.get("scenario_path") or p)), fmus=fmus,
                            stop=ov.get("stop"), step=ov.get("step"), algorithm=ov.get("algorithm"),
                            set=ov.get("set") if isinstance(ov.get("set"), dict) else None, origin=str(p))
    if archive is not None:
        import dataclasses
        sc = dataclasses.replace(sc, archive=archive)
    return sc


#: what a run's 'overrides' may hold, and the JSON types of each (a run.json records them as the run took them)
_OVERRIDE_TYPES = {"stop": (int, float), "step": (int, float), "algorithm": (str,), "set": (dict,),
                   "fmu_path": (list,)}


def _recorded_overrides(p: Path, meta: dict) -> dict:
    """The recorded ``overrides``, checked: a table of the keys a run records, each of its type; anything else
    is refused (ScenarioError), never dropped (a rerun without an override the run had is another run)."""
    from .errors import ScenarioError
    ov = meta.get("overrides")
    if ov is None:
        return {}
    if not isinstance(ov, dict):
        raise ScenarioError(str(p), [f"'overrides': expected a table (stop, step, algorithm, set), got "
                                     f"{type(ov).__name__} {ov!r}"])
    problems = []
    for key, val in ov.items():
        types = _OVERRIDE_TYPES.get(key)
        if types is None:
            problems.append(f"'overrides.{key}': not something a run records (expected one of "
                            f"{', '.join(_OVERRIDE_TYPES)})")
        elif isinstance(val, bool) or not isinstance(val, types):
            problems.append(f"'overrides.{key}': expected {' or '.join(t.__name__ for t in types)}, got "
                            f"{type(val).__name__} {val!r}")
    if problems:
        raise ScenarioError(str(p), problems)
    return ov


def _read_run_json(p: Path) -> dict:
    """The ``run.json`` as a dict: a regular file, size-capped, valid JSON (ScenarioError otherwise)."""
    from .errors import ScenarioError
    from .safeio import FileRefused, read_regular
    try:
        meta = json.loads(read_regular(p, "run.json", max_bytes=MAX_RUN_JSON_BYTES))
    except FileRefused as e:
        raise ScenarioError(str(p), [str(e).removeprefix(f"{p}: ")]) from None
    except ValueError as e:
        raise ScenarioError(str(p), [f"not valid JSON ({e})"]) from None
    if not isinstance(meta, dict):
        raise ScenarioError(str(p), [f"expected a JSON object (a run.json), got {type(meta).__name__}"])
    return meta


def _components_match(text: str, comps: dict) -> list[str]:
    """Problems unless the components of the scenario text are exactly the recorded ones."""
    import tomllib
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return []            # load_scenario_text reports it, with its line
    named = doc.get("components") if isinstance(doc.get("components"), dict) else {}
    out = [f"component '{n}': the scenario text names it but 'components' records no FMU for it; a rerun "
           "only runs FMUs pinned by hash" for n in named if n not in comps]
    out += [f"component '{n}': recorded in 'components' but not in the scenario text" for n in comps
            if n not in named]
    return out


def _recorded_sha(c: dict) -> str | None:
    sha = c.get("sha256")
    return sha if isinstance(sha, str) and len(sha) == 64 else None


def _pinned_fmus(meta: dict, comps: dict, problems: list[str]) -> dict[str, str]:
    """``{component: FMU file}`` of a scenario file's run, each checked where it lies and by hash."""
    from .safeio import FileRefused, sha256_file, unsafe_location
    fmus: dict[str, str] = {}
    for name, c in comps.items():
        f = Path(str(c.get("fmu", "")))
        want = _recorded_sha(c)
        if not f.is_absolute() or want is None:
            problems.append(f"component '{name}': expected an absolute 'fmu' path and its 'sha256', got "
                            f"{c.get('fmu')!r} and {c.get('sha256')!r}")
            continue
        if not f.is_file():
            problems.append(f"component '{name}': the FMU that ran, {f}, no longer exists")
            continue
        why = unsafe_location(f)
        if why:
            problems.append(f"component '{name}': {f} lies where another user could replace it ({why}); copy it "
                            "into a folder of your own and rerun the scenario file")
            continue
        try:
            sha = sha256_file(f, "FMU")
        except FileRefused as e:
            problems.append(f"component '{name}': {e}")
            continue
        if sha != want:
            problems.append(f"component '{name}': {f} has changed since the run (sha256 {sha[:12]}..., the run "
                            f"used {want[:12]}...): rebuild it from the recorded commit "
                            f"{(meta.get('git') or {}).get('commit') if isinstance(meta.get('git'), dict) else None} "
                            "or rerun the scenario file")
            continue
        fmus[name] = str(f)
    return fmus


def _ssp_fmus(p: Path, ssp: dict, comps: dict, problems: list[str]) -> tuple[dict[str, str], dict | None]:
    """``{component: FMU file}`` of an SSP's run: the recorded SSP copied into a new private
    folder while hashed, the recorded members extracted from that copy and hashed."""
    from .archive import ArchiveError, make_extraction_dir, open_archive, safe_name
    from .safeio import FileRefused, copy_hashed, sha256_file
    path, want, members = ssp.get("path"), ssp.get("sha256"), ssp.get("members")
    if not isinstance(path, str) or not isinstance(want, str) or not isinstance(members, dict) \
            or set(members) != set(comps) or not all(isinstance(m, str) and safe_name(m) for m in members.values()):
        problems.append("'rerun.ssp': expected {path, sha256, members} with one archive member per component")
        return {}, None
    folder = make_extraction_dir("armcosim-rerun-")        # 0700, ours, removed at exit
    copy = folder / "scenario.ssp"
    try:
        sha = copy_hashed(path, copy, "SSP")
    except (FileRefused, OSError) as e:
        problems.append(f"the SSP that ran: {e}" if str(path) in str(e) else f"the SSP that ran, {path}: {e}")
        return {}, None
    if sha != want:
        problems.append(f"the SSP that ran, {path}, has changed since the run (sha256 {sha[:12]}..., the run used "
                        f"{want[:12]}...); run the SSP itself to use the changed file")
        return {}, None
    fmus: dict[str, str] = {}
    try:
        with open_archive(copy, what="SSP") as z:
            wanted = sorted({safe_name(m) for m in members.values()})
            missing = [m for m in wanted if m not in z]
            if missing:
                problems.append(f"the SSP {path} has no member {missing[0]!r}")
                return {}, None
            os.mkdir(folder / "fmus", 0o700)
            z.extract(folder / "fmus", wanted)
    except ArchiveError as e:
        problems.append(str(e))
        return {}, None
    finally:
        copy.unlink(missing_ok=True)
    for name, member in members.items():
        f = folder / "fmus" / safe_name(member)
        got = sha256_file(f, "FMU", max_bytes=0)       # in our private folder: what the master extracts
        if got != _recorded_sha(comps[name]):
            problems.append(f"component '{name}': {member} in {path} is not the FMU that ran (sha256 {got[:12]}...)")
            continue
        fmus[name] = str(f)
    return fmus, {"path": path, "sha256": want, "members": dict(members)}
