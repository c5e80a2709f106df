"""Running ``demoforge`` as a user does: a real process, and its one-line errors."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path


def with_ctrl_c() -> None:
    """``preexec_fn`` of a child that must see SIGINT: a shell's background job (``cmd &``,
    ``nohup``) ignores it, and the child would inherit that from the test run."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_cli(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``python -m demoforge ARGS`` in a fresh process; its output as text."""
    return subprocess.run(
        [sys.executable, "-m", "demoforge", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def assert_one_error_line(result: subprocess.CompletedProcess[str], pattern: str) -> None:
    """Exit 2, no traceback, exactly one stderr line, and it contains ``pattern``."""
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert pattern in lines[0], lines[0]
