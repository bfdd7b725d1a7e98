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

__all__ = ["Grid", "RandomDraw", "SweepSpecError", "design", "parse_vary", "run_key"]


class SweepSpecError(ArmCosimError, ValueError):
    """A ``--vary`` specification (or a sweep option) is invalid; nothing was run.

    ``problems`` lists every problem found, each naming the option and what was expected.
    """

    def __init__(self, problems: Sequence[str]):
        self.problems = list(problems)
        n = len(self.problems)
        super().__init__(f"{n} problem{'s' if n != 1 else ''} in the sweep specification:\n"
                         + "\n".join(f"  - {p}" for p in self.problems))


@dataclass(frozen=True)
class Grid:
    """Values of one variable, every one of which is run (a factor of the full factorial)."""

    name: str
    values: tuple

    def __len__(self) -> int:
        return len(self.values)


@dataclass(frozen=True)
class RandomDraw:
    """``n`` values of one variable drawn from ``dist`` (``"normal"``: mean ``a``, standard
    deviation ``b``; ``"uniform"``: on ``[a, b)``)."""

    name: str
    dist: str
    a: float
    b: float
    n: int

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


def _parse_spec(name: str, spec: Any, problems: list[str]) -> Grid | RandomDraw | None:
    where = f"--vary {name}"
    if not isinstance(spec, str):                       # Python API: a sequence of values
        try:
            values = tuple(spec)
        except TypeError:
            problems.append(f"{where}: expected a spec string or a sequence of values, got {type(spec).__name__}")
            return None
        if not values:
            problems.append(f"{where}: expected at least one value, got an empty sequence")
            return None
        return Grid(name, values)
    text = spec.strip()
    m = _RANDOM.match(text.replace(" ", ""))
    if m:
        dist = m.group(1)
        a = _number(m.group(2), f"{where}: {dist} first parameter", problems)
        b = _number(m.group(3), f"{where}: {dist} second parameter", problems)
        n = int(m.group(4))
        if n < 1:
            problems.append(f"{where}: expected at least 1 draw (xN with N >= 1), got x{n}")
        if a is None or b is None:
            return None
        if dist == "normal" and not b >= 0:
            problems.append(f"{where}: normal(mu, sigma) needs sigma >= 0, got sigma = {b}")
        if dist == "uniform" and not a <= b:
            problems.append(f"{where}: uniform(a, b) needs a <= b, got a = {a}, b = {b}")
        return RandomDraw(name, dist, float(a), float(b), n)
    if re.match(r"^(normal|uniform)\b", text) or re.match(r"^\w+\(", text):
        problems.append(f"{where}: expected normal(mu,sigma)xN or uniform(a,b)xN (e.g. normal(2,0.1)x64), "
                        f"got {text!r}")
        return None
    m = _GRID.match(text.replace(" ", ""))
    if m:
        a, b, s = (_number(g, f"{where}: grid a:b:step", problems) for g in m.groups())
        if a is None or b is None or s is None:
            return None
        if s == 0 or (b - a) * s < 0:
            problems.append(f"{where}: grid a:b:step needs a step of the sign of b - a (and not 0), "
                            f"got {a}:{b}:{s}")
            return None
        n = int(math.floor((b - a) / s + 1e-9)) + 1
        if n > 1_000_000:
            problems.append(f"{where}: grid {a}:{b}:{s} has {n} points; expected at most 1e6")
            return None
        if all(isinstance(x, int) for x in (a, b, s)):
            return Grid(name, tuple(a + k * s for k in range(n)))
        return Grid(name, tuple(_clean(a + k * s) for k in range(n)))
    from ..scenario import parse_override_value

    value = parse_override_value(text)
    values = tuple(value) if isinstance(value, list) else (value,)
    if not values:
        problems.append(f"{where}: expected at least one value, got an empty list")
        return None
    bad = [v for v in values if not isinstance(v, (bool, int, float))]
    if bad:
        problems.append(f"{where}: expected a:b:step, [v1, v2, ...] of numbers/booleans, normal(mu,sigma)xN "
                        f"or uniform(a,b)xN, got {text!r}")
        return None
    return Grid(name, values)


def parse_vary(text: str) -> tuple[str, str]:
    """Split ``NAME=SPEC`` (the CLI form) into ``(name, spec)``.

    Raises
    ------
    SweepSpecError
        If there is no ``=`` or the name is not ``instance.variable``.
    """
    if "=" not in text:
        raise SweepSpecError([f"--vary {text!r}: expected NAME=SPEC, e.g. --vary plant.m_b=normal(2,0.1)x64"])
    name, spec = text.split("=", 1)
    name = name.strip()
    if not _NAME.match(name):
        raise SweepSpecError([f"--vary {text!r}: expected NAME as instance.variable (e.g. controller.gamma0[2]), "
                              f"got {name!r}"])
    return name, spec


def design(vary: Mapping[str, Any], *, seed: int = 0) -> list[dict[str, Any]]:
    """The design points: full factorial of the grids times the random draws.

    Parameters
    ----------
    vary : mapping of str to spec
        ``{"controller.gamma0[2]": "150:200:10", "plant.m_b": "normal(2,0.1)x64"}``; a spec is
        a string as on the command line or a sequence of values (a grid).
    seed : int
        Seed of the random draws.

    Returns
    -------
    list of dict
        One ``{name: value}`` per run, grids in the given order (the first varies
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
    for name, spec in vary.items():
        if not _NAME.match(name):
            problems.append(f"--vary {name}: expected NAME as instance.variable (e.g. plant.m_b)")
            continue
        f = _parse_spec(name, spec, problems)
        if f is not None:
            factors.append(f)
    grids = [f for f in factors if isinstance(f, Grid)]
    randoms = [f for f in factors if isinstance(f, RandomDraw)]
    sizes = {r.n for r in randoms}
    if len(sizes) > 1:
        problems.append("random variables are drawn together (draw i of each forms sample i), so they need the "
                        "same N; got " + ", ".join(f"{r.name} x{r.n}" for r in randoms))
    if problems:
        raise SweepSpecError(problems)
    n_random = randoms[0].n if randoms else 1
    draws = {r.name: r.draw(seed) for r in randoms}
    points = []
    for combo in itertools.product(*(g.values for g in grids)):
        base = dict(zip((g.name for g in grids), combo))
        for i in range(n_random):
            p = dict(base)
            for r in randoms:
                p[r.name] = draws[r.name][i]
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
