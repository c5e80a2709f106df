"""Which code made a benchmark table, and when: ``commit abc1234, 2026-12-20``."""

from __future__ import annotations

import os
import platform
import shlex
import subprocess
import tempfile
import time
from argparse import ArgumentParser, Namespace
from collections.abc import Sequence
from datetime import date
from pathlib import Path


def code_commit() -> str:
    """The checkout's short commit, ``+changes`` when tracked files differ from it
    (``unknown`` outside a git checkout)."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], capture_output=True, text=True, check=False
        ).stdout.strip()

    commit = git("rev-parse", "--short", "HEAD") or "unknown"
    changed = git("status", "--porcelain", "--untracked-files=no")
    return commit + ("+changes" if changed and commit != "unknown" else "")


def commit_and_date() -> str:
    """The checkout's short commit (marked when tracked files differ from it) and today."""
    commit, _, changed = code_commit().partition("+")
    dirty = " with uncommitted changes" if changed else ""
    return f"commit {commit}{dirty}, {date.today().isoformat()}"


def study_header(script: str, arguments: Sequence[str], started: float) -> list[str]:
    """The "Command" and "Machine" lines of a resumable study's table.

    ``arguments``: the command line's (``--nice`` left out: it changes no number);
    ``started``: this invocation's ``time.perf_counter()`` at its start.
    """
    home = str(Path.home())
    shown = (  # a path under this machine's home folder as the shell's ~
        "~" + shlex.quote(a[len(home) :]) if a.startswith(home + os.sep) else shlex.quote(a)
        for a in arguments
        if a != "--nice"
    )
    command = " ".join(["python", f"benchmarks/{script}", *shown])
    return [
        f"Command: `{command}`  ",
        f"Machine: {os.cpu_count()} CPUs, {platform.machine()}, Python "
        f"{platform.python_version()}; {commit_and_date()}; this invocation "
        f"{time.perf_counter() - started:.0f} s, the rest read from the records.",
    ]


def write_table(out: Path, lines: Sequence[str]) -> None:
    """Write the markdown table ``lines`` to ``out`` (folders made), and print it."""
    text = "\n".join(lines)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)


def add_study_options(parser: ArgumentParser, records: str) -> None:
    """The options every resumable study has: ``--nice``, ``--results``, ``--work``, ``--out``."""
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    parser.add_argument("--results", type=Path, help=f"records (default: results/{records}/)")
    parser.add_argument("--work", type=Path, help="scratch: sources and generated runs")
    parser.add_argument("--out", type=Path, help="the markdown table")


def study_paths(args: Namespace, name: str) -> Path:
    """Fill ``args.results`` and ``args.work`` (a temp folder with ``--quick``), lower the
    priority with ``--nice``; return where the table goes."""
    if args.nice:
        os.nice(19)
    scratch = Path(tempfile.gettempdir()) / f"demoforge-{name}-quick"
    quick = args.quick
    args.results = args.results or (
        scratch / "results" if quick else Path(f"benchmarks/results/{name}")
    )
    args.work = args.work or (scratch / "work" if quick else Path(f"runs/{name}"))
    return Path(
        args.out or (scratch / f"{name}.md" if quick else Path(f"benchmarks/results/{name}.md"))
    )
