"""Which code made a benchmark table, and when: ``commit abc1234, 2026-12-20``."""

from __future__ import annotations

import subprocess
from datetime import date


def commit_and_date() -> str:
    """The checkout's short commit (marked when tracked files differ from it) and today."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], capture_output=True, text=True, check=False
        ).stdout.strip()

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    changed = git("status", "--porcelain", "--untracked-files=no")
    dirty = " with uncommitted changes" if changed else ""
    return f"commit {commit}{dirty}, {date.today().isoformat()}"
