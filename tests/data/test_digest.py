"""A dataset's digest: the same for the same demos' arrays, different for any change."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import h5py

from demoforge.data.hdf5_layout import dataset_digest, iter_demos
from demoforge.data.sources import write_source_dataset


def test_the_same_demos_written_twice_have_the_same_digest(
    source_file: Callable[[str, int], Path], tmp_path: Path
) -> None:
    demos = list(iter_demos(source_file("stack", 0)))
    first, second = tmp_path / "first.hdf5", tmp_path / "second.hdf5"
    write_source_dataset(first, "stack", demos, 0)
    write_source_dataset(second, "stack", demos, 0)
    with h5py.File(second, "r+") as f:  # attributes are not data
        f["data"].attrs["note"] = "written on another day"
    assert dataset_digest(second) == dataset_digest(first)
    assert len(dataset_digest(first)) == 64


def test_one_changed_value_or_fewer_demos_change_the_digest(
    source_file: Callable[[str, int], Path], tmp_path: Path
) -> None:
    original = source_file("stack", 0)
    changed = tmp_path / "changed.hdf5"
    shutil.copy(original, changed)
    with h5py.File(changed, "r+") as f:
        f["data/demo_0/actions"][3, 0] += 1e-6
    assert dataset_digest(changed) != dataset_digest(original)
    assert dataset_digest(original, num_demos=0) != dataset_digest(original)
