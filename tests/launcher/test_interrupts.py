"""SIGINT and SIGTERM inside ``sigterm_as_keyboard_interrupt`` are one KeyboardInterrupt, counted.

The count is how the launcher tells an interrupt that a C++ extension turned into its own error
(pybind11 re-raises a callback's KeyboardInterrupt as a RuntimeError) from a real error, without
reading the error's text.
"""

from __future__ import annotations

import os
import signal
import time

import pytest

from acorn.launcher.processes import interrupts_received, sigterm_as_keyboard_interrupt


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_in_the_block_raises_keyboard_interrupt_and_is_counted(signum: int) -> None:
    before = interrupts_received()
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with pytest.raises(KeyboardInterrupt), sigterm_as_keyboard_interrupt():
        os.kill(os.getpid(), signum)
        time.sleep(5)  # the handler runs at the next bytecode; never reached
    assert interrupts_received() == before + 1
    assert {s: signal.getsignal(s) for s in handlers} == handlers  # the handlers before are back


def test_an_error_without_an_interrupt_leaves_the_count() -> None:
    before = interrupts_received()
    with pytest.raises(RuntimeError), sigterm_as_keyboard_interrupt():
        raise RuntimeError("Unable to convert call argument")  # the text alone is no interrupt
    assert interrupts_received() == before
