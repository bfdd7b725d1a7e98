"""Sweep designs: ``--vary NAME=SPEC`` parsed into grids and random draws, and the design's runs.

See :mod:`armcosim.sweep.runner` for the specifications and how they combine.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import ArmCosimError

__all__ = ["GRID_FORMS", "Grid", "RandomDraw", "SweepSpecError", "axis_name", "design", "is_grid", "parse_grid",
           "parse_vary", "run_key", "split_names", "varied_names"]


class SweepSpecError(ArmCosimError, ValueError):
    """A ``--vary`` specification (or a sweep option) is invalid; nothing was run.

    ``problems`` lists every problem found, each naming the option and what was expected.
    """

    def __init__(self, problems: Sequence[str]):
        self.problems = list(problems)
        n = len(self.problems)
        super().__init__(f"{n} problem{'s' if n != 1 else ''} in the sweep specification:\n"
                         + "\n".join(f"  - {p}" for p in self.problems))


def _names_default_to_name(axis) -> None:
    """An axis that names no tied variables sets the one variable it is named after."""
    if not axis.names:
        object.__setattr__(axis, "names", (axis.name,))


@dataclass(frozen=True)
class Grid:
    """Values of one axis, every one of which is run (a factor of the full factorial).

    ``name`` is the axis as given (``"plant.m_b"``, or ``"controller.kp[1],controller.kp[2]"``
    for tied variables); ``names`` the variables it sets (one, or several tied together).
    """

    name: str
    values: tuple
    names: tuple[str, ...] = ()

    def __post_init__(self):
        _names_default_to_name(self)

    def __len__(self) -> int:
        return len(self.values)


@dataclass(frozen=True)
class RandomDraw:
    """``n`` values of one axis drawn from ``dist`` (``"normal"``: mean ``a``, standard
    deviation ``b``; ``"uniform"``: on ``[a, b)``); tied variables all get the same draw."""

    name: str
    dist: str
    a: float
    b: float
    n: int
    names: tuple[str, ...] = ()

    def __post_init__(self):
        _names_default_to_name(self)

    def draw(self, seed: int) -> tuple[float, ...]:
        """The n values for ``seed`` (PCG64 seeded with ``(seed, crc32(name))``)."""
        import numpy as np

        rng = np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(self.name.encode())]))
        x = rng.normal(self.a, self.b, self.n) if self.dist == "normal" else rng.uniform(self.a, self.b, self.n)
        return tuple(float(v) for v in x)


_NAME = re.compile(r"^[A-Za-z_][\w]*\.[A-Za-z_][\w.]*(\[\d+\])?$")
_GRID = re.compile(r"^([^:\[\]]+):([^:\[\]]+):([^:\[\]]+)$")
_RANDOM = re.compile(r"^(normal|uniform)\(([^,()]+),([^,()]+)\)\s*[xX]\s*(\d+)$")
_INT = re.compile(r"^[+-]?\d+$")
_MAX_POINTS = 1_000_000

#: The grid forms, one line each (``armcosim sweep --help``, ``analyze sweep --help``, docs/scenario-format.md).
GRID_FORMS = ("a:b:n=N      N points from a to b, both included (numpy.linspace(a, b, N))",
              "a:b:step=S   a, a+S, a+2S, ... up to b (b included when it is on the grid)",
              "a:b:S        the same as a:b:step=S (armcosim sweep only: analyze sweep read a:b:N as a count)")


def _number(text: str, what: str, problems: list[str]):
    t = text.strip()
    if _INT.match(t):
        return int(t)
    try:
        v = float(t)
    except ValueError:
        problems.append(f"{what}: expected a number, got {t!r}")
        return None
    if not math.isfinite(v):
        problems.append(f"{what}: expected a finite number, got {t!r}")
        return None
    return v


def _clean(v: float) -> float:
    """``a + k*step`` rounded to 12 significant digits (0.1*3 -> 0.3, not 0.30000000000000004)."""
    return float(f"{v:.12g}")


def is_grid(text: str) -> bool:
    """Whether ``text`` has the shape of a grid ``a:b:...`` (see :data:`GRID_FORMS`)."""
    return bool(_GRID.match(text.replace(" ", "")))


def parse_grid(text: str, where: str, problems: list[str], *, bare_step: bool = True) -> tuple | None:
    """The values of a grid spec (:data:`GRID_FORMS`), or None with the problems added.

    ``a:b:n=N`` is a count (the values of ``numpy.linspace(a, b, N)``; integers when ``a``,
    ``b`` are written as integers and every value is whole), ``a:b:step=S`` a step (the k-th
    value ``a + k*S``, up to ``b``; integers when all three are written as integers).  The
    bare ``a:b:S`` is the step form where ``bare_step`` (``armcosim sweep``); elsewhere
    (``analyze sweep``, whose ``a:b:N`` was a count) it is refused with a message naming both
    forms, so an old ``25:900:36`` is never silently read as a step.
    """
    m = _GRID.match(text.replace(" ", ""))
    if not m:
        problems.append(f"{where}: expected a grid a:b:n=N (N points) or a:b:step=S, got {text!r}")
        return None
    ta, tb, tc = m.groups()
    kind = "step"
    if tc.startswith("n="):
        kind, tc = "count", tc[2:]
    elif tc.startswith("step="):
        tc = tc[5:]
    elif "=" in tc:
        problems.append(f"{where}: expected a:b:n=N (N points) or a:b:step=S, got {text!r}")
        return None
    elif not bare_step:
        problems.append(f"{where}: {text!r} is ambiguous here (this command used to read a:b:N as N points); "
                        f"write {ta}:{tb}:n={tc} for {tc} points from {ta} to {tb}, or {ta}:{tb}:step={tc} "
                        f"for a step of {tc}")
        return None
    form = "a:b:n=N" if kind == "count" else "a:b:step=S"
    a = _number(ta, f"{where}: grid {form}: a", problems)
    b = _number(tb, f"{where}: grid {form}: b", problems)
    if kind == "count":
        if not _INT.match(tc.strip()):
            problems.append(f"{where}: grid a:b:n=N needs a whole number of points N >= 1, got n={tc}")
            return None
        n = int(tc)
        if n < 1 or n > _MAX_POINTS:
            problems.append(f"{where}: grid a:b:n=N needs 1 <= N <= 1e6 points, got n={n}")
            return None
        if a is None or b is None:
            return None
        import numpy as np

        vals = [float(v) for v in np.linspace(a, b, n)]
        if isinstance(a, int) and isinstance(b, int) and all(v.is_integer() for v in vals):
            return tuple(int(v) for v in vals)
        return tuple(vals)
    s = _number(tc, f"{where}: grid {form}: S", problems)
    if a is None or b is None or s is None:
        return None
    if s == 0 or (b - a) * s < 0:
        problems.append(f"{where}: grid a:b:step=S needs a step of the sign of b - a (and not 0), "
                        f"got {a}:{b}:step={s}")
        return None
    n = int(math.floor((b - a) / s + 1e-9)) + 1
    if n > _MAX_POINTS:
        problems.append(f"{where}: grid {a}:{b}:step={s} has {n} points; expected at most 1e6")
        return None
    if all(isinstance(x, int) for x in (a, b, s)):
        return tuple(a + k * s for k in range(n))
    # a point within 1e-9 steps of 0 is 0 (0.3 - 3*0.1 is -5.6e-17, which no rounding to
    # significant digits removes); the others to 12 significant digits
    return tuple(0.0 if abs(a + k * s) < 1e-9 * abs(s) else _clean(a + k * s) for k in range(n))


def _scalar_or_vector(v: Any) -> bool:
    ok = (bool, int, float)
    if isinstance(v, (list, tuple)):
        return bool(v) and all(isinstance(x, ok) for x in v)
    return isinstance(v, ok)


def _parse_spec(name: str, spec: Any, problems: list[str],
                names: tuple[str, ...] = ()) -> Grid | RandomDraw | None:
    where = f"--vary {name}"
    names = names or (name,)
    if not isinstance(spec, str):                       # Python API / scenario file: a sequence of values
        try:
            values = tuple(spec)
        except TypeError:
            problems.append(f"{where}: expected a spec string or a sequence of values, got {type(spec).__name__}")
            return None
        if not values:
            problems.append(f"{where}: expected at least one value, got an empty sequence")
            return None
        return Grid(name, tuple(list(v) if isinstance(v, tuple) else v for v in values), names)
    text = spec.strip()
    m = _RANDOM.match(text.replace(" ", ""))
    if m:
        dist = m.group(1)
        a = _number(m.group(2), f"{where}: {dist} first parameter", problems)
        b = _number(m.group(3), f"{where}: {dist} second parameter", problems)
        n = int(m.group(4)) if len(m.group(4)) < 10 else _MAX_POINTS + 1
        if n < 1 or n > _MAX_POINTS:
            problems.append(f"{where}: expected 1 to {_MAX_POINTS} draws (xN), got x{m.group(4)}")
            return None
        if a is None or b is None:
            return None
        if dist == "normal" and not b >= 0:
            problems.append(f"{where}: normal(mu, sigma) needs sigma >= 0, got sigma = {b}")
        if dist == "uniform" and not a <= b:
            problems.append(f"{where}: uniform(a, b) needs a <= b, got a = {a}, b = {b}")
        return RandomDraw(name, dist, float(a), float(b), n, names)
    if re.match(r"^(normal|uniform)\b", text) or re.match(r"^\w+\(", text):
        problems.append(f"{where}: expected normal(mu,sigma)xN or uniform(a,b)xN (e.g. normal(2,0.1)x64), "
                        f"got {text!r}")
        return None
    if is_grid(text):
        values = parse_grid(text, where, problems)
        return None if values is None else Grid(name, values, names)
    from ..scenario import parse_override_value

    value = parse_override_value(text)
    values = tuple(value) if isinstance(value, list) else (value,)
    if not values:
        problems.append(f"{where}: expected at least one value, got an empty list")
        return None
    if not all(_scalar_or_vector(v) for v in values):
        problems.append(f"{where}: expected a:b:n=N, a:b:step=S, [v1, v2, ...] of numbers/booleans, "
                        f"[[v1, v2], [w1, w2], ...] (whole vectors), normal(mu,sigma)xN or uniform(a,b)xN, "
                        f"got {text!r}")
        return None
    return Grid(name, values, names)


def split_names(key: Any) -> tuple[str, ...]:
    """The variables of an axis key: ``"a.x"`` -> ``("a.x",)``; tied variables as
    ``"a.x[1],a.x[2]"`` or a tuple ``("a.x[1]", "a.x[2]")``."""
    parts = key if isinstance(key, (tuple, list)) else str(key).split(",")
    return tuple(str(p).strip() for p in parts)


def axis_name(key: Any) -> str:
    """The axis key as one string (``"a.x[1],a.x[2]"`` for a tuple of names)."""
    return ",".join(split_names(key))


def parse_vary(text: str) -> tuple[str, str]:
    """Split ``NAME=SPEC`` (the CLI form) into ``(name, spec)``; ``NAME`` may be several
    tied variables, ``NAME1,NAME2=SPEC`` (one axis that sets them all).

    Raises
    ------
    SweepSpecError
        If there is no ``=`` or a name is not ``instance.variable``.
    """
    if "=" not in text:
        raise SweepSpecError([f"--vary {text!r}: expected NAME=SPEC, e.g. --vary plant.m_b=normal(2,0.1)x64"])
    name, spec = text.split("=", 1)
    names = split_names(name)
    bad = [n for n in names if not _NAME.match(n)]
    if bad:
        raise SweepSpecError([f"--vary {text!r}: expected NAME as instance.variable (e.g. controller.gamma0[2]; "
                              f"tied variables as NAME1,NAME2), got {bad[0]!r}"])
    return ",".join(names), spec


def varied_names(vary: Mapping[Any, Any]) -> list[str]:
    """Every variable a design sets, in order (tied variables one by one)."""
    return [n for key in vary for n in split_names(key)]


def _tie_problems(vary: Mapping[Any, Any]) -> list[str]:
    """A variable set by two axes (also a vector and one of its elements)."""
    problems: list[str] = []
    owner: dict[str, str] = {}
    for key in vary:
        axis = axis_name(key)
        names = split_names(key)
        if len(set(names)) != len(names):
            problems.append(f"--vary {axis}: a variable is named twice in the tie")
        for n in dict.fromkeys(names):
            base = n.split("[", 1)[0]
            for other, where in owner.items():
                if other == n or (other.split("[", 1)[0] == base and ("[" not in n or "[" not in other)):
                    if where == axis:                # a vector and one of its elements in one tie
                        problems.append(f"--vary {axis}: {other} and {n} set the same variable (a vector and "
                                        f"its element); name each variable once in the tie")
                        continue
                    problems.append(f"--vary {axis}: {n} is also set by --vary {where}; vary each variable once "
                                    f"(tie them in one axis: --vary NAME1,NAME2=SPEC)")
            owner[n] = axis
    return problems


def _distribute(names: tuple[str, ...], value: Any) -> dict[str, Any]:
    """One axis value -> ``{variable: value}``: one variable gets it as it is; tied variables
    share it, or, given a list of one value per variable, take one each."""
    if len(names) == 1:
        return {names[0]: value}
    if isinstance(value, (list, tuple)) and len(value) == len(names):
        return dict(zip(names, value))
    return {n: value for n in names}


#: The most runs one sweep design may have (the product of the grid sizes times the number
#: of random draws), checked before a point is made: a short ``[sweep]`` table of a few
#: grids multiplies to more points than memory holds (issue 26). ``ARMCOSIM_MAX_SWEEP_RUNS``
#: sets another limit.
MAX_RUNS = 100_000


def max_runs() -> int:
    import os
    text = os.environ.get("ARMCOSIM_MAX_SWEEP_RUNS", "").strip()
    return int(text) if text.isdigit() else MAX_RUNS


def _size_problems(grids: list[Grid], randoms: list[RandomDraw]) -> list[str]:
    total = randoms[0].n if randoms else 1
    for g in grids:
        total *= len(g)
    cap = max_runs()
    if total <= cap:
        return []
    sizes = " x ".join([str(len(g)) for g in grids] + ([str(randoms[0].n)] if randoms else []))
    return [f"the design has {total} runs ({sizes}), more than the limit of {cap}; vary fewer values (or set "
            "ARMCOSIM_MAX_SWEEP_RUNS to allow more)"]


def design(vary: Mapping[Any, Any], *, seed: int = 0) -> list[dict[str, Any]]:
    """The design points: full factorial of the grids times the random draws.

    Parameters
    ----------
    vary : mapping of axis to spec
        ``{"controller.gamma0[2]": "150:200:step=10", "plant.m_b": "normal(2,0.1)x64"}``; a
        spec is a string as on the command line or a sequence of values (a grid; a vector's
        base name takes whole vectors, ``{"controller.kp": [[25, 25], [100, 100]]}``).  An
        axis key naming several variables (``"controller.kp[1],controller.kp[2]"`` or a
        tuple) ties them: each value of the axis sets all of them (or, a list of one value
        per variable, one each).
    seed : int
        Seed of the random draws.

    Returns
    -------
    list of dict
        One ``{variable: value}`` per run, grids in the given order (the first varies
        slowest), the random sample index fastest.

    Raises
    ------
    SweepSpecError
        With every problem found.
    """
    problems: list[str] = []
    if not vary:
        problems.append("nothing to vary: give at least one --vary NAME=SPEC")
    factors = []
    for key, spec in vary.items():
        names = split_names(key)
        axis = ",".join(names)
        bad = [n for n in names if not _NAME.match(n)]
        if bad:
            problems.append(f"--vary {axis}: expected NAME as instance.variable (e.g. plant.m_b), got {bad[0]!r}")
            continue
        f = _parse_spec(axis, spec, problems, names)
        if f is not None:
            factors.append(f)
    problems += _tie_problems(vary)
    grids = [f for f in factors if isinstance(f, Grid)]
    randoms = [f for f in factors if isinstance(f, RandomDraw)]
    sizes = {r.n for r in randoms}
    if len(sizes) > 1:
        problems.append("random variables are drawn together (draw i of each forms sample i), so they need the "
                        "same N; got " + ", ".join(f"{r.name} x{r.n}" for r in randoms))
    if not problems:
        problems += _size_problems(grids, randoms)
    if problems:
        raise SweepSpecError(problems)
    n_random = randoms[0].n if randoms else 1
    draws = {r.name: r.draw(seed) for r in randoms}
    points = []
    for combo in itertools.product(*(g.values for g in grids)):
        base: dict[str, Any] = {}
        for g, v in zip(grids, combo):
            base.update(_distribute(g.names, v))
        for i in range(n_random):
            p = dict(base)
            for r in randoms:
                p.update(_distribute(r.names, draws[r.name][i]))
            points.append(p)
    return points


def run_key(scenario_sha256: str, values: Mapping[str, Any], fixed: Mapping[str, Any]) -> str:
    """Identity of a run: 16 hex digits of SHA-256 over the scenario hash, varied values and
    fixed overrides (JSON, sorted keys; floats by their shortest exact repr).

    Parameters
    ----------
    scenario_sha256 : str
        Hash of the scenario file.
    values : mapping
        The varied variables' values of this run.
    fixed : mapping
        The fixed overrides (``set``, ``stop``, ``step``, ``algorithm``).
    """
    doc = {"scenario": scenario_sha256, "vary": {k: values[k] for k in sorted(values)},
           "fixed": {k: fixed[k] for k in sorted(fixed)}}
    text = json.dumps(doc, sort_keys=True, allow_nan=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
