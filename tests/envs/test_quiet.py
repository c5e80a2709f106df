"""A Ctrl-C during a C extension's constructor waits until the object is whole."""

from __future__ import annotations

import signal

import pytest

from demoforge.envs.quiet import ctrl_c_deferred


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
