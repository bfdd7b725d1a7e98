"""armcosim.signals.exit_code_for, a public function: the exit status a command gives for an interruption.

Its promise (docstring, docs/robustness.md): 128 + the signal. An ``Interrupted`` carries its signal; a plain
``KeyboardInterrupt`` (what Python's own SIGINT handler raises, and what a library raises to stop us) is Ctrl-C:
130, the shell's convention, never the 1 of a failed run."""
from __future__ import annotations

import signal

import pytest

from armcosim.signals import HANDLED, Interrupted, exit_code_for, signal_name

pytestmark = pytest.mark.unit


def test_a_plain_keyboard_interrupt_is_ctrl_c():
    assert exit_code_for(KeyboardInterrupt()) == 128 + int(signal.SIGINT) == 130
    assert exit_code_for(KeyboardInterrupt("stopped by a callback")) == 130


@pytest.mark.parametrize("signum", HANDLED)
def test_each_handled_signal_gives_128_plus_it(signum):
    e = Interrupted(signum)
    assert exit_code_for(e) == 128 + int(signum)
    assert signal_name(exit_code_for(e) - 128) in str(e)
