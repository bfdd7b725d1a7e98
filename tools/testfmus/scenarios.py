"""Scenario files (TOML text) of the C test FMUs, for the tests that run them.

:func:`scenario` writes the ``[experiment]``, ``[components.*]`` and ``[[connections]]``
tables that most of those tests need, in the order and layout the tests used to type out
by hand (so line numbers in error messages stay where they were); :func:`source_into` is
the smallest system the master's tests run: ``CSource`` ``src`` feeding one component.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping


def scenario(*, stop, step, components: Mapping[str, str | tuple[str, str]],
             connections: Iterable[tuple[str, str]] = (), algorithm: str | None = None,
             order: Iterable[str] | None = None, start=None, tail: str = "") -> str:
    """The TOML text of a scenario.

    Parameters
    ----------
    stop, step, start : float or str
        ``[experiment]`` values, written with ``str()`` (give a string to keep a spelling
        such as ``"1e-4"``); ``start`` is left out when None.
    components : mapping
        instance name -> FMU file name, or -> ``(FMU file name, "k = 3.0, x0 = 1.0")``, the
        inside of the component's ``parameters`` inline table.
    connections : iterable of (str, str)
        ``("src.y", "int.u")`` pairs, one ``[[connections]]`` table each.
    algorithm : str, optional
        ``[experiment] algorithm``, left out when None.
    order : iterable of str, optional
        ``[experiment] order`` (Gauss-Seidel's stepping order), left out when None.
    tail : str
        text appended as is (``[metadata]``, ``[output]``, ``[[events]]`` ...).
    """
    lines = ["", "[experiment]"]
    if start is not None:
        lines.append(f"start = {start}")
    lines += [f"stop = {stop}", f"step = {step}"]
    if algorithm is not None:
        lines.append(f'algorithm = "{algorithm}"')
    if order is not None:
        lines.append("order = [" + ", ".join(f'"{name}"' for name in order) + "]")
    for name, spec in components.items():
        fmu, parameters = (spec, None) if isinstance(spec, str) else spec
        lines += [f"[components.{name}]", f'fmu = "{fmu}"']
        if parameters:
            lines.append(f"parameters = {{ {parameters} }}")
    for source, target in connections:
        lines += ["[[connections]]", f'from = "{source}"', f'to = "{target}"']
    return "\n".join(lines) + "\n" + tail


def source_into(name: str = "int", fmu: str = "CIntegrator.fmu", *, stop=1.0, step=0.1,
                algorithm: str | None = None, tail: str = "") -> str:
    """``CSource`` ``src`` (y = offset + slope t) whose ``y`` feeds ``<name>.u`` of ``fmu``:
    :func:`scenario` with these two components and that one connection."""
    return scenario(stop=stop, step=step, algorithm=algorithm, tail=tail,
                    components={"src": "CSource.fmu", name: fmu}, connections=[("src.y", f"{name}.u")])


def events(*timed: tuple[float, str]) -> str:
    """``[[events]]`` tables (after a blank line), one per ``(time, '"g.k" = 2.0, ...')`` pair,
    the second the inside of the event's ``set`` inline table; to append to a scenario."""
    return "\n" + "".join(f"[[events]]\ntime = {time}\nset = {{ {values} }}\n" for time, values in timed)
