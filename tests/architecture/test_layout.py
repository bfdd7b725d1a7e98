"""The package's layering, checked statically from the source (every import, also inside functions).

- no import cycle between the modules of ``armcosim`` (module granularity, strongly connected
  components by :func:`armcosim.master.algorithms.strongly_connected`, itself checked below);
- no module imports another module's private (``_name``) attribute, nor reads one on another
  object (``x._name``, x not self/cls/super()) but the few listed with a reason;
- the generic core names no paper and no model: it imports paper code only through the
  registry ``armcosim.papers`` and has no paper or model name in its code (strings included,
  docstrings and comments excluded).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

SRC = Path(__file__).resolve().parents[2] / "src"
PKG = SRC / "armcosim"
#: The generic core: these subpackages / modules must not know about any paper.
CORE = ("armcosim.scenario", "armcosim.master", "armcosim.sweep", "armcosim.cli", "armcosim.results",
        "armcosim.plotting", "armcosim.figures", "armcosim.errors", "armcosim.outputs", "armcosim.signals",
        "armcosim.archive", "armcosim.safeio")
#: Names of the papers' models and of the papers themselves.
PAPER_WORDS = ("TwoLinkArm", "AdaptiveComputedTorque", "EllipseTrajectory", "CoopArms", "CoopAdaptive", "CoopRBF",
               "CoopTrajectory", "fotouhi", "Fotouhi", "ge2000", "Ge, Huang")


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PKG.rglob("*.py")):
        rel = p.relative_to(SRC).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _imports(name: str) -> list[tuple[str, str | None, int]]:
    """``(module, attribute or None, line)`` for every import of an armcosim module in ``name``."""
    tree = ast.parse(MODULES[name].read_text())
    base = name if _is_package(name) else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names if a.name.split(".")[0] == "armcosim"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = base.split(".")
                parts = parts[:len(parts) - (node.level - 1)]
                mod = ".".join(parts + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "armcosim":
                continue
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.append((sub, None, node.lineno) if sub in MODULES else (mod, a.name, node.lineno))
    return out


#: Upward imports allowed (each would close a cycle); keep it empty.
KNOWN_UPWARD: set[tuple[str, str]] = set()


def _graph(*, allow=KNOWN_UPWARD) -> dict[str, set[str]]:
    g: dict[str, set[str]] = {m: set() for m in MODULES}
    for m in MODULES:
        for target, _, _ in _imports(m):
            while target not in MODULES and "." in target:
                target = target.rpartition(".")[0]
            if target in MODULES and target != m and (m, target) not in allow:
                g[m].add(target)
    return g


def _cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (the master's own Tarjan)."""
    from armcosim.master.algorithms import strongly_connected
    return sorted(sorted(c) for c in strongly_connected(sorted(g), {v: sorted(w) for v, w in g.items()})
                  if len(c) > 1)


def test_the_checker_sees_the_package():
    g = _graph()
    assert "armcosim.master.execution" in g and "armcosim.master.fmi.binding" in g["armcosim.master.execution"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycles():
    assert _cycles(_graph()) == []


def test_the_known_upward_imports_still_exist():
    """An allowance that is no longer needed is dropped from KNOWN_UPWARD."""
    g = _graph(allow=set())
    assert all(b in g[a] for a, b in KNOWN_UPWARD), [e for e in KNOWN_UPWARD if e[1] not in g[e[0]]]


def test_no_private_names_imported_across_modules():
    bad = []
    for m in MODULES:
        for target, attr, line in _imports(m):
            if attr and attr.startswith("_") and not attr.startswith("__") and target != m:
                bad.append(f"{MODULES[m].relative_to(SRC)}:{line}: from {target} import {attr}")
    assert bad == []


#: ``_name`` attributes of the namedtuple API (documented public, underscored against field clashes).
NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_field_defaults", "_make"}
#: ``(module, expression)`` of the private attributes read on another object, each with its reason.
KNOWN_PRIVATE_ATTRIBUTES = {
    # the stdlib's type of every foreign function pointer: ctypes has no public name for it
    ("armcosim.master.fastloop", "ctypes._CFuncPtr"),
    # os._exit is the documented way to end a forked child without running the parent's cleanup
    ("armcosim.sweep.runner", "os._exit"),
    # python-control's right-hand side of an interconnected system (no public f(t, x, u))
    ("armcosim.papers.fotouhi1999.analysis.linearize", "loop._rhs"),
    # the path of a loaded library: ctypes.CDLL keeps it as _name only (fmpy loads a foreign FMU's)
    ("armcosim.master.execution", "c.fmu.dll._name"),
}


def _private_attribute_reads(m: str) -> list[tuple[int, str]]:
    """``(line, expression)`` of every ``x._name`` in module ``m`` where x is not self, cls or super()."""
    out = []
    for node in ast.walk(ast.parse(MODULES[m].read_text())):
        if not (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")):
            continue
        base = node.value
        if isinstance(base, ast.Name) and base.id in ("self", "cls") or node.attr in NAMEDTUPLE_API:
            continue
        if isinstance(base, ast.Call) and isinstance(base.func, ast.Name) and base.func.id == "super":
            continue
        out.append((node.lineno, ast.unparse(node)))
    return out


def test_no_private_attributes_read_across_objects():
    """A module reads another object's private attribute only where KNOWN_PRIVATE_ATTRIBUTES says why.

    An object's ``_name`` is its class's business: the compiled loop (master/fastloop.py), for
    one, gets what it needs of an Execution through the declared ``fastloop.LoopHost``.
    """
    bad = [f"{MODULES[m].relative_to(SRC)}:{line}: {expr}" for m in MODULES
           for line, expr in _private_attribute_reads(m) if (m, expr) not in KNOWN_PRIVATE_ATTRIBUTES]
    assert bad == []
    stale = [e for e in KNOWN_PRIVATE_ATTRIBUTES if e[1] not in {x for _, x in _private_attribute_reads(e[0])}]
    assert stale == [], "no longer needed: drop them from KNOWN_PRIVATE_ATTRIBUTES"


def _code_strings_and_names(path: Path) -> list[tuple[int, str]]:
    """Identifiers and string constants of the code, without docstrings."""
    tree = ast.parse(path.read_text())
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docs.add(id(first.value))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            out.append((node.lineno, node.value))
        elif isinstance(node, ast.Name):
            out.append((node.lineno, node.id))
        elif isinstance(node, ast.Attribute):
            out.append((node.lineno, node.attr))
    return out


def test_the_core_names_no_paper_and_no_model():
    bad = []
    for m, path in MODULES.items():
        if not m.startswith(CORE):
            continue
        for target, _, line in _imports(m):
            if target.startswith(("armcosim.papers.", "armcosim.models")):
                bad.append(f"{path.relative_to(SRC)}:{line}: imports {target}")
        for line, text in _code_strings_and_names(path):
            hit = next((w for w in PAPER_WORDS if w in text), None)
            if hit:
                bad.append(f"{path.relative_to(SRC)}:{line}: names {hit!r}: {text[:60]!r}")
    assert bad == []
