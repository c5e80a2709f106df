"""Shared fixtures: recorded source files, made once per test session."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest

from demoforge.data.sources import record_expert_demos, write_source_dataset

# MuJoCo picks its GL backend when first imported, by whichever test imports it first (robosuite
# does so on collection): offscreen EGL, as the library itself defaults to, for every test.
os.environ.setdefault("MUJOCO_GL", "egl")

# Modules that take longest, collected first: with -n the workers take whole modules in
# collection order, and the longest one, taken last, would run alone at the end.
LONGEST_FIRST = ("test_readme.py",)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Put the modules of ``LONGEST_FIRST`` ahead of the others (each keeping its order)."""
    items.sort(key=lambda item: item.path.name not in LONGEST_FIRST)


@pytest.fixture(scope="session")
def source_file(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str, int], Path]:
    """``source_file(task, seed)``: an HDF5 file with one scripted demo (images included)."""
    made: dict[tuple[str, int], Path] = {}

    def make(task: str, seed: int = 0) -> Path:
        if (task, seed) not in made:
            path = tmp_path_factory.mktemp("sources") / f"{task}-{seed}.hdf5"
            write_source_dataset(path, task, record_expert_demos(task, 1, seed), seed)
            made[task, seed] = path
        return made[task, seed]

    return make
