"""Every Python a test starts is ``sys.executable``, the interpreter running the suite (issue 23).

In a venv, ``os.path.realpath(sys.executable)`` is the *base* interpreter, and ``python3`` on
PATH (a bare name in a command, a ``#!/usr/bin/env python3`` script the test writes) may be any
interpreter: on a machine whose base had the project's packages (installed there by an earlier
CI run) such a test passed, and on a new user's machine, whose base has none, it failed. This
check reads the source of ``tests/`` and ``tools/`` (the helpers tests share) with ``ast``: a
grep-style rule, so it names file and line, and it is itself checked on snippets that break it.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[2]
SCANNED = ("tests", "tools")

#: a command word that starts a Python by name (python, python3, python3.11, /usr/bin/python3, ...)
_PYTHON_WORD = re.compile(r"^(?:\S*/)?python[\d.]*$")
#: the same inside a shell command string: at its start or after a separator (;, &&, ||, |, $( )
_PYTHON_IN_SHELL = re.compile(r"(?:^|[;&|(]\s*|\$\(\s*)(?:\S*/)?python[\d.]*(?=\s|$)")
_BASE = ("sys.base_prefix", "sys.base_exec_prefix")
_SPAWNERS = {"run", "Popen", "call", "check_call", "check_output", "getoutput", "getstatusoutput",
             "system", "popen", "execv", "execve", "execvp", "execvpe", "execl", "execlp", "spawnv", "spawnvp",
             "create_subprocess_exec", "create_subprocess_shell"}


def _dotted(node: ast.AST) -> str:
    """``os.path.realpath`` for an attribute chain, '' for anything else."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return ""


def _is_sys_executable(node: ast.AST) -> bool:
    return _dotted(node) == "sys.executable"


def _first_word(node: ast.AST) -> ast.AST | None:
    """The first element of a command given as a list or tuple literal."""
    if isinstance(node, (ast.List, ast.Tuple)) and node.elts:
        return node.elts[0]
    return None


def problems_in(source: str, filename: str = "<source>") -> list[str]:
    """Every place in ``source`` that starts, or names for starting, a Python other than ``sys.executable``."""
    found = []
    tree = ast.parse(source, filename)
    for node in ast.walk(tree):
        where = f"{filename}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Call):
            name = _dotted(node.func)
            args = list(node.args)
            # realpath(sys.executable) / Path(sys.executable).resolve(): the base interpreter in a venv
            if name.endswith(("realpath", "readlink", "abspath")) and args and _is_sys_executable(args[0]):
                found.append(f"{where}: {name}(sys.executable) leaves the venv (the base interpreter)")
            if (isinstance(node.func, ast.Attribute) and node.func.attr == "resolve"
                    and isinstance(node.func.value, ast.Call) and node.func.value.args
                    and _is_sys_executable(node.func.value.args[0])):
                found.append(f"{where}: Path(sys.executable).resolve() leaves the venv (the base interpreter)")
            if name.endswith("which") and args and isinstance(args[0], ast.Constant) \
                    and isinstance(args[0].value, str) and _PYTHON_WORD.match(args[0].value):
                found.append(f"{where}: which({args[0].value!r}) finds a Python on PATH, not sys.executable")
            if name.rsplit(".", 1)[-1] in _SPAWNERS and args:
                first = _first_word(args[0])
                if isinstance(first, ast.Constant) and isinstance(first.value, str) \
                        and _PYTHON_WORD.match(first.value):
                    found.append(f"{where}: a command starting {first.value!r}: use sys.executable")
                if isinstance(args[0], ast.Constant) and isinstance(args[0].value, str) \
                        and _PYTHON_IN_SHELL.search(args[0].value):
                    found.append(f"{where}: a shell command running {args[0].value.split()[0]!r}: "
                                 "use shlex.quote(sys.executable)")
                if isinstance(args[0], (ast.List, ast.Tuple)):
                    for e in args[0].elts[1:]:
                        if isinstance(e, ast.Constant) and isinstance(e.value, str) \
                                and _PYTHON_IN_SHELL.search(e.value) and e.value.lstrip()[:1] not in ("-", ""):
                            found.append(f"{where}: a shell command running python by name: "
                                         "use shlex.quote(sys.executable)")
            # a path built from the base installation (os.path.join(sys.base_prefix, "bin", ...), Path(...))
            if (name.endswith("join") or name.endswith("Path")) and any(_dotted(a) in _BASE for a in args):
                found.append(f"{where}: a path built from sys.base_prefix is the base interpreter's")
        elif isinstance(node, ast.Attribute) and _dotted(node) == "sys._base_executable":
            found.append(f"{where}: sys._base_executable is the base interpreter")
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and re.match(r"#!\s*/\S*python|#!\s*/\S*env\s+python", node.value):
            found.append(f"{where}: a script with a '#!...python' line runs whatever python PATH has: "
                         "start it as [sys.executable, script]")
    return found


def _scanned_files() -> list[Path]:
    files = []
    for top in SCANNED:
        files += [p for p in sorted((ROOT / top).rglob("*.py")) if "__pycache__" not in p.parts]
    return files


def test_no_test_starts_a_python_other_than_sys_executable():
    files = _scanned_files()
    assert len(files) > 50          # the scan saw the suite (a wrong ROOT would scan nothing and pass)
    found = []
    for path in files:
        found += problems_in(path.read_text(encoding="utf-8"), str(path.relative_to(ROOT)))
    assert not found, "tests start a Python other than sys.executable:\n" + "\n".join(found)


@pytest.mark.parametrize("snippet", [
    "import os, sys, subprocess\nsubprocess.run([os.path.realpath(sys.executable), '-c', 'pass'])",
    "import sys\nfrom pathlib import Path\npy = Path(sys.executable).resolve()",
    "import subprocess\nsubprocess.run(['python3', '-c', 'import fmpy'])",
    "import subprocess\nsubprocess.check_output(('/usr/bin/python3', 'x.py'))",
    "import subprocess\nsubprocess.run('python3 -m pytest', shell=True)",
    "import subprocess\nsubprocess.run(['sh', '-c', 'cd /tmp && python3 probe.py'])",
    "import shutil\npy = shutil.which('python3')",
    "import sys, os\npy = os.path.join(sys.base_prefix, 'bin', 'python3')",
    "import sys\npy = sys._base_executable",
    "p.write_text('#!/usr/bin/env python3\\nimport fmpy\\n')",
])
def test_the_check_finds_each_way_out_of_the_venv(snippet):
    assert problems_in(snippet), snippet


@pytest.mark.parametrize("snippet", [
    "import sys, subprocess\nsubprocess.run([sys.executable, '-c', 'pass'])",
    "import sys, shlex, subprocess\nsubprocess.run(['sh', '-c', f'{shlex.quote(sys.executable)} -m armcosim.cli'])",
    "import subprocess\nsubprocess.run(['gcc', '-shared', 'x.c'])",
    "'''Runs python3 -m pytest in the docs.'''",
    "import sys\nassert home == sys.base_prefix",
])
def test_the_check_passes_the_venv_interpreter(snippet):
    assert problems_in(snippet) == [], snippet
