"""Keep C extensions quiet: what they print past Python, and what a Ctrl-C half-way leaves.

Output of ``--json`` commands must be pure JSON, and pybullet writes its build banner and
connection arguments with C ``printf``, past Python's ``sys.stdout``; a user cares for neither.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
from collections.abc import Iterator


def _flush_c_stdio() -> None:
    """Flush C's stdio buffers, so text printed inside the block lands where fd 1 points then."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def c_output_silenced() -> Iterator[None]:
    """Point file descriptors 1 and 2 at /dev/null for the duration of the block."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no usable fds (e.g. some embedded interpreters): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            os.dup2(devnull.fileno(), 2)
            yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        _flush_c_stdio()
        for fd, copy in enumerate(saved, start=1):
            os.dup2(copy, fd)
            os.close(copy)


@contextlib.contextmanager
def ctrl_c_deferred() -> Iterator[None]:
    """Hold a Ctrl-C that comes during the block until the block is done, then deliver it.

    pybullet's ``BulletClient`` keeps its connection only once ``connect`` returns: a
    KeyboardInterrupt in between leaves an object whose ``__del__`` prints a traceback when
    the interrupted command exits. Off the main thread, which runs no Python signal handler,
    nothing changes.
    """
    previous = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or previous is None:
        yield
        return
    caught: list[int] = []
    signal.signal(signal.SIGINT, lambda signum, _frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        signal.raise_signal(signal.SIGINT)
