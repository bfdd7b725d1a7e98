"""Type checks at the Python API boundary: one :class:`~armcosim.errors.ArgumentError` in the user's words."""
from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from .errors import ArgumentError

__all__ = ["need_mapping", "need_names", "need_path", "need_result", "need_scenario"]


def _got(value: Any) -> str:
    text = repr(value)
    kind = type(value).__name__
    return f"{'an' if kind[:1] in 'aeiouAEIOU' else 'a'} {kind} {text if len(text) <= 60 else text[:57] + '...'}"


def need_path(call: str, name: str, value: Any, *, scenario_too: bool = False) -> None:
    """``value`` must be a path (str or os.PathLike), or with ``scenario_too`` a Scenario."""
    if isinstance(value, (str, os.PathLike)):
        return
    from .scenario import Scenario
    if scenario_too and isinstance(value, Scenario):
        return
    what = "a path (str or pathlib.Path) or a Scenario" if scenario_too else "a path (str or pathlib.Path)"
    raise ArgumentError(f"{call}: {name}: expected {what}, got {_got(value)}")


def need_scenario(call: str, value: Any) -> None:
    """``value`` must be a loaded Scenario (a path gets the advice to load it first)."""
    from .scenario import Scenario
    if isinstance(value, Scenario):
        return
    hint = (f"; load it first: armcosim.load_scenario({str(value)!r})" if isinstance(value, (str, os.PathLike))
            else "")
    raise ArgumentError(f"{call}: scenario: expected a Scenario (from armcosim.load_scenario), got {_got(value)}"
                        f"{hint}")


def need_mapping(call: str, name: str, value: Any, *, example: str, optional: bool = True,
                 tuple_keys: bool = False) -> None:
    """``value`` must be a mapping with str keys (or None when ``optional``); ``tuple_keys``:
    a key may also be a tuple of str (a sweep's tied names)."""
    if value is None and optional:
        return
    if not isinstance(value, Mapping):
        raise ArgumentError(f"{call}: {name}: expected a mapping {example}, got {_got(value)}")
    bad = [k for k in value if not (isinstance(k, str) or (tuple_keys and isinstance(k, tuple) and k
                                                           and all(isinstance(x, str) for x in k)))]
    if bad:
        raise ArgumentError(f"{call}: {name}: keys must be names (str) such as {example}, got {_got(bad[0])}")


def need_names(call: str, name: str, value: Any) -> None:
    """``value`` must be a list of column names (or None); a lone str is refused (it would be read as letters)."""
    if value is None:
        return
    if isinstance(value, str):
        raise ArgumentError(f"{call}: {name}: expected a list of names, got the string {value!r} "
                            f"(write [{value!r}])")
    try:
        items = list(value)
    except TypeError:
        raise ArgumentError(f"{call}: {name}: expected a list of names, got {_got(value)}") from None
    bad = [x for x in items if not isinstance(x, (str, list, tuple))]
    if bad:
        raise ArgumentError(f"{call}: {name}: expected names (str), got {_got(bad[0])}")


def need_result(call: str, name: str, value: Any, *, of: type, folder_too: bool = False) -> None:
    """``value`` must be an ``of`` (the caller's SimulationResult: this module imports none of the
    package's, so that results.py can use it too), or with ``folder_too`` a run folder path."""
    if isinstance(value, of) or (folder_too and isinstance(value, (str, os.PathLike))):
        return
    what = "a SimulationResult or a run folder" if folder_too else "a SimulationResult (from run_scenario or load)"
    raise ArgumentError(f"{call}: {name}: expected {what}, got {_got(value)}")
