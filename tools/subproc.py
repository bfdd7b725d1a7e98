"""What a test shows of a child process that failed: the head and the tail of its output.

A child's first lines say why it died (``ModuleNotFoundError: No module named 'fmpy'``) and its
last lines what it did last; tools such as valgrind put pages of noise between the two, so a
message with only the tail hides the cause (issue 23). ``report(proc)`` gives both, for an
assertion message: ``assert proc.returncode == 0, report(proc)``.
"""
from __future__ import annotations

import subprocess

__all__ = ["head_and_tail", "report"]


def head_and_tail(text: str | bytes | None, *, lines: int = 25) -> str:
    """The first and the last ``lines`` lines of ``text``, with a marker of how many were left out."""
    if text is None:
        return ""
    if isinstance(text, bytes):
        text = text.decode(errors="replace")
    rows = text.splitlines()
    if len(rows) <= 2 * lines:
        return "\n".join(rows)
    return "\n".join([*rows[:lines], f"... ({len(rows) - 2 * lines} lines left out) ...", *rows[-lines:]])


def report(proc: subprocess.CompletedProcess, *, lines: int = 25) -> str:
    """Exit status, command, and the head and tail of stdout and stderr of a finished child process."""
    args = proc.args if isinstance(proc.args, str) else " ".join(map(str, proc.args))
    return (f"exit {proc.returncode}: {args}\n"
            f"--- stdout (head and tail) ---\n{head_and_tail(proc.stdout, lines=lines)}\n"
            f"--- stderr (head and tail) ---\n{head_and_tail(proc.stderr, lines=lines)}")
