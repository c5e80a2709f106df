"""A Ctrl-C during a C extension's constructor waits until the object is whole."""

from __future__ import annotations

import signal
from collections.abc import Iterator

import pytest

from demoforge.envs.quiet import ctrl_c_deferred


@pytest.fixture(autouse=True)
def _ctrl_c_interrupts() -> Iterator[None]:
    """Ctrl-C raises KeyboardInterrupt here, as in a terminal, however pytest was started.

    A process started in the background by a non-interactive shell (a CI runner, ``nohup``)
    inherits SIGINT ignored, and Python then leaves it ignored.
    """
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def test_a_ctrl_c_in_the_block_comes_when_the_block_is_done() -> None:
    done = []
    with pytest.raises(KeyboardInterrupt), ctrl_c_deferred():
        signal.raise_signal(signal.SIGINT)
        done.append("the rest of the block ran")
    assert done == ["the rest of the block ran"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_no_ctrl_c_no_interruption() -> None:
    with ctrl_c_deferred():
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
