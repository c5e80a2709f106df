"""Ctrl-C: one line saying what was kept and how to go on, exit code 130."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from clitools import run_cli, with_ctrl_c


def interrupt_when(args: list[str | Path], ready: Callable[[], bool], cwd: Path) -> tuple[int, str]:
    """Start ``demoforge ARGS``, send SIGINT once ``ready()``; (exit code, stderr)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "demoforge", *map(str, args)],
        cwd=cwd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=with_ctrl_c,
    )
    deadline = time.monotonic() + 240
    while not ready() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    return process.returncode, stderr


def test_ctrl_c_in_generate_says_how_many_demos_were_kept(
    source_file: Callable[[str, int], Path], tmp_path: Path
) -> None:
    run = tmp_path / "run"
    args: list[str | Path] = ["generate", "-t", "pick-place", "-s", source_file("pick-place", 0),
                              "-n", "500", "-o", run]  # fmt: skip
    stats = run / "stats.json"
    code, stderr = interrupt_when(
        args, lambda: stats.exists() and json.loads(stats.read_text())["successes"] >= 2, tmp_path
    )
    lines = stderr.strip().splitlines()
    assert code == 130 and len(lines) == 1, stderr
    assert lines[0].startswith("interrupted after ") and lines[0].endswith(
        " of 500 demos; rerun with --resume to continue"
    )
    kept = int(lines[0].split()[2])
    assert kept >= 2
    resumed = run_cli(*args[:-2], "-n", kept + 1, "-o", run, "--resume")
    assert resumed.returncode == 0, resumed.stderr


def test_ctrl_c_in_record_writes_nothing(tmp_path: Path) -> None:
    code, stderr = interrupt_when(
        ["record", "--task", "stack", "--num", "50", "--out", "s.hdf5"],
        lambda: any(tmp_path.glob(".s.hdf5.*.tmp")),  # recording: its partial file is open
        tmp_path,
    )
    assert code == 130 and stderr.strip().startswith("interrupted"), stderr
    assert stderr.strip().endswith("nothing written to s.hdf5") and len(stderr.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []  # neither the file nor its partial one


def test_ctrl_c_wrapped_by_a_c_extension_is_still_an_interruption() -> None:
    """numba, loading a cached kernel when Ctrl-C comes, raises a SystemError caused by it."""
    import pytest

    from demoforge.cli import _ctrl_c_says
    from demoforge.errors import Interrupted

    with pytest.raises(Interrupted, match="stopped"), _ctrl_c_says(lambda: "stopped"):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("returned a result with an exception set") from exc
    with pytest.raises(ValueError), _ctrl_c_says(lambda: "stopped"):
        raise ValueError("not an interruption")


def test_ctrl_c_in_a_finaliser_still_interrupts() -> None:
    """Python swallows a KeyboardInterrupt raised in a finaliser or a weakref callback (it
    reports it as unraisable and goes on); the CLI's hook raises it again in the main thread."""
    code = (
        "import signal, sys, time\n"
        "from demoforge.cli import _deliver_swallowed_interrupt\n"
        # as in a terminal: a job started in the background inherits SIGINT ignored, and
        # then Python has no Ctrl-C to deliver (its interrupt_main does nothing)
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "if sys.argv[1] == 'hook':\n"
        "    sys.unraisablehook = _deliver_swallowed_interrupt\n"
        "class Finalised:\n"
        "    def __del__(self):\n"
        "        raise KeyboardInterrupt  # as if Ctrl-C came while it ran\n"
        "try:\n"
        "    Finalised()\n"
        "    for _ in range(100):\n"
        "        time.sleep(0.01)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted')\n"
        "else:\n"
        "    print('ignored')\n"
    )
    for hook, seen in (("hook", "interrupted"), ("none", "ignored")):
        result = subprocess.run(
            [sys.executable, "-c", code, hook], capture_output=True, text=True, timeout=60
        )
        assert result.stdout.strip() == seen, (hook, result.stdout, result.stderr)
