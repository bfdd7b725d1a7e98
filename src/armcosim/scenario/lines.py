"""Line numbers of a scenario file's keys (``tomllib`` gives none), for error messages.

:func:`key_lines` scans the TOML text: table headers (``[experiment]``,
``[components.plant]``, ``[[connections]]`` counted as ``[[connections]] #3``) and the
``key = value`` lines under them, keyed the way the checks name them
(``[experiment].step``, ``[components.plant].parameters.m_b``, ``[[events]] #1.time``,
``description``). :func:`line_of` finds the line of a problem's place, falling back to
its nearest enclosing key (``[components.g].parameters.kk`` in an inline table: the
``parameters`` line).

An SSP scenario has the same places, mapped by :func:`armcosim.scenario.ssp.ssp_key_lines`
to ``"N of FILE"`` (``"31 of SystemStructure.ssd"``, or an ``.ssv`` file in the archive), so a
message reads ``case.ssp: line 31 of SystemStructure.ssd: ...``.
"""
from __future__ import annotations

import re
from collections.abc import Mapping

__all__ = ["key_lines", "line_of"]



def _header(line: str) -> tuple[str, str] | None:
    """``("[[" or "[", name)`` of a table header line (``[a.b]``, ``[[events]]``, a comment
    allowed after it), else ``None``. A scan, linear in the line's length: the regular
    expression it replaces (``\\s*([^\\]]+?)\\s*`` between the brackets) backtracked at cubic
    cost, 28 s for one 1.2 KB line (issue 26)."""
    s = line.strip()
    if not s.startswith("["):
        return None
    opening = "[[" if s.startswith("[[") else "["
    end = s.find("]", len(opening))
    name = s[len(opening):end].strip() if end >= 0 else ""
    if not name:
        return None
    rest = s[end + 1:]
    rest = (rest[1:] if rest.startswith("]") else rest).lstrip()
    return (opening, name) if not rest or rest.startswith("#") else None
_KEY = re.compile(r'^\s*("(?:[^"\\]|\\.)*"|\'[^\']*\'|[A-Za-z0-9_\-]+(?:\s*\.\s*[A-Za-z0-9_\-]+)*)\s*=')


def _unquote(key: str) -> str:
    key = key.strip()
    if len(key) >= 2 and key[0] == key[-1] and key[0] in "\"'":
        return key[1:-1]
    return ".".join(p.strip() for p in key.split("."))


def key_lines(text: str) -> dict[str, int]:
    """``{place: line}`` (1-based) for the tables and keys of a TOML scenario text."""
    out: dict[str, int] = {}
    table = ""
    counts: dict[str, int] = {}
    in_multiline = None
    for no, line in enumerate(text.splitlines(), start=1):
        if in_multiline:
            if in_multiline in line:
                in_multiline = None
            continue
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        m = _header(line)
        if m and not _KEY.match(line):
            name = ".".join(_unquote(p) for p in m[1].split("."))
            if m[0] == "[[":
                counts[name] = counts.get(name, 0) + 1
                table = f"[[{name}]] #{counts[name]}"
            else:
                table = f"[{name}]"
            out.setdefault(table, no)
            if "." in name and m[0] == "[":
                head, last = name.rsplit(".", 1)
                out.setdefault(f"[{head}].{last}", no)
            continue
        k = _KEY.match(line)
        if k:
            key = _unquote(k.group(1))
            place = f"{table}.{key}" if table else key
            out.setdefault(place, no)
            if table.startswith("[") and not table.startswith("[[") and "." in table:
                # [components.plant.parameters] m_b = ... is named [components.plant].parameters.m_b
                head, last = table[1:-1].rsplit(".", 1)
                out.setdefault(f"[{head}].{last}.{key}", no)
            rest = line[k.end():]
            for quote in ('"""', "'''"):
                if rest.count(quote) == 1:
                    in_multiline = quote
    return out


def line_of(lines: Mapping[str, int | str] | None, where: str) -> int | str | None:
    """The line of ``where`` (a check's place, e.g. ``[components.g].parameters.k``), else of
    the nearest key that encloses it; ``None`` if unknown."""
    if not lines or not where:
        return None
    place = re.sub(r" \([^()]*->[^()]*\)", "", where)         # "[[connections]] #2 (a.y -> b.u).from"
    place = place.replace("override ", "\0")                  # overrides are not in the file
    if "\0" in place:
        return None
    while place:
        if place in lines:
            return lines[place]
        cut = max(place.rfind("."), place.rfind("["))
        if cut <= 0:
            break
        place = place[:cut]
    return lines.get(place) or lines.get(f"[{place}]")       # an unknown top-level table: "bogus" -> "[bogus]"
