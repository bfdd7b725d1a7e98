"""Where the FMUs named in a scenario are looked for: the one FMU search path."""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

__all__ = ["find_fmu", "fmu_search_path"]


def fmu_search_path(scenario_dir: Path, *, extra: Sequence[str | os.PathLike] | None = None) -> list[Path]:
    """Folders searched for an FMU named in a scenario, in order.

    1. the scenario file's folder, 2. ``extra`` (the ``fmu_path`` option),
    3. each folder of ``$ARMCOSIM_FMU_PATH`` (``os.pathsep``-separated),
    4. ``build/fmus`` under the current directory, 5. ``build/fmus`` under the
    scenario folder's parent.

    Parameters
    ----------
    scenario_dir : pathlib.Path
        The scenario file's folder.
    extra : sequence of path-like, optional
        Folders given by the caller (``--fmu-path``), searched after ``scenario_dir``.

    Returns
    -------
    list of pathlib.Path
        Resolved folders, without repeats.
    """
    dirs: list[Path] = [scenario_dir]
    dirs += [Path(p) for p in (extra or ())]
    env = os.environ.get("ARMCOSIM_FMU_PATH", "")
    dirs += [Path(p) for p in env.split(os.pathsep) if p]
    dirs += [Path.cwd() / "build" / "fmus", scenario_dir.parent / "build" / "fmus"]
    out: list[Path] = []
    for d in dirs:
        d = d.resolve()
        if d not in out:
            out.append(d)
    return out


def find_fmu(name: str | os.PathLike, search: Sequence[Path]) -> Path | None:
    """First existing ``folder/name`` in ``search`` (or ``name`` itself if absolute).

    Parameters
    ----------
    name : str or path-like
        The FMU file as written in the scenario.
    search : sequence of pathlib.Path
        Folders, from :func:`fmu_search_path`.

    Returns
    -------
    pathlib.Path or None
        The resolved file, ``None`` if it is in none of the folders.
    """
    p = Path(name).expanduser()
    if p.is_absolute():
        return p if p.is_file() else None
    for d in search:
        q = d / p
        if q.is_file():
            return q.resolve()
    return None
