"""Progress bars on a terminal: replay and export count demos against the known total."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

# rich draws its bars only on a terminal; these make it believe stderr is one.
TERMINAL = {"FORCE_COLOR": "1", "TTY_INTERACTIVE": "1", "COLUMNS": "120"}


def bars(*args: str | Path, cwd: Path) -> str:
    """What the progress bars of ``demoforge ARGS`` drew on stderr, without escape codes."""
    done = subprocess.run(
        [sys.executable, "-m", "demoforge", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, **TERMINAL},
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", done.stderr)


def bar_counts(*args: str | Path, cwd: Path) -> set[str]:
    """The ``done/total`` counts the progress bar of ``demoforge ARGS`` drew on stderr."""
    return set(re.findall(r"\b(\d+/[\d?]+)\b", bars(*args, cwd=cwd)))


@pytest.fixture
def dataset(source_file: Callable[[str, int], Path]) -> Path:
    return source_file("pick-place", 0)


def test_replay_counts_against_the_number_of_demos(dataset: Path, tmp_path: Path) -> None:
    counts = bar_counts("replay", dataset, "--task", "pick-place", cwd=tmp_path)
    assert "1/1" in counts and not any(c.endswith("/?") for c in counts), counts


def test_export_shows_a_bar_that_completes(dataset: Path, tmp_path: Path) -> None:
    counts = bar_counts("export", dataset, "--format", "robomimic", "--out", "exp", cwd=tmp_path)
    assert "1/1" in counts, counts


def test_a_bar_shows_the_time_left_beside_the_time_spent(dataset: Path, tmp_path: Path) -> None:
    drawn = bars("replay", dataset, "--task", "pick-place", cwd=tmp_path)
    assert re.search(r"\d+:\d\d:\d\d elapsed", drawn), drawn
    assert re.search(r"(\d+:\d\d:\d\d|-:--:--) left", drawn), drawn
