"""Running ``demoforge`` as a user does: a real process, and its one-line errors."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
_FENCE = re.compile(r"^( *)```(\w+)\n(.*?)^\1```$", re.MULTILINE | re.DOTALL)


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


def readme_block(language: str, word: str) -> str:
    """The one ``language`` code block of README.md that contains ``word``, dedented."""
    (code,) = [
        textwrap.dedent(code)
        for _, lang, code in _FENCE.findall(README.read_text())
        if lang == language and word in code
    ]
    return code


def run_python(code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """``python -c CODE`` in ``cwd``, as a user runs a snippet (Hugging Face's cache in cwd)."""
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, "HF_HOME": str(cwd / ".hf")},
        timeout=300,
    )
