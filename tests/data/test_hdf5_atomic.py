"""Dataset writes are atomic: a failure leaves neither a partial file nor a temporary one."""

from __future__ import annotations

import gc
import hashlib
import weakref
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from demoforge.core.demo import Demo
from demoforge.data import DatasetWriter, read_demo, write_demos
from demoforge.data.atomic import write_text_atomic
from demoforge.errors import DatasetError

from .factories import make_demo


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def failing_after(demos: list[Demo], n: int) -> Iterator[Demo]:
    yield from demos[:n]
    raise RuntimeError("generator crashed")


@pytest.fixture
def demos() -> list[Demo]:
    rng = np.random.default_rng(0)
    return [make_demo(rng, 5) for _ in range(4)]


def test_crashing_iterator_leaves_nothing(tmp_path: Path, demos: list[Demo]) -> None:
    path = tmp_path / "out.hdf5"
    with pytest.raises(RuntimeError, match="generator crashed"):
        write_demos(path, failing_after(demos, 2), {}, np.random.default_rng(0))
    assert list(tmp_path.iterdir()) == []


def test_crashing_iterator_keeps_existing_file(tmp_path: Path, demos: list[Demo]) -> None:
    path = tmp_path / "out.hdf5"
    write_demos(path, demos[:1], {}, np.random.default_rng(0))
    before = digest(path)
    with pytest.raises(RuntimeError, match="generator crashed"):
        write_demos(path, failing_after(demos, 2), {}, np.random.default_rng(0))
    assert digest(path) == before
    assert list(tmp_path.iterdir()) == [path]
    assert len(read_demo(path, 0)) == 5


def failing_create_dataset(monkeypatch: pytest.MonkeyPatch, after: int, error: Exception) -> None:
    """Make h5py's dataset creation raise ``error`` once ``after`` datasets were made."""
    original = h5py.Group.create_dataset
    calls = {"n": 0}

    def create_dataset(self: h5py.Group, *args: Any, **kwargs: Any) -> h5py.Dataset:
        calls["n"] += 1
        if calls["n"] > after:
            raise error
        return original(self, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", create_dataset)


@pytest.mark.parametrize("after", [0, 3, 25])
def test_disk_error_mid_write_is_a_dataset_error(
    tmp_path: Path, demos: list[Demo], monkeypatch: pytest.MonkeyPatch, after: int
) -> None:
    path = tmp_path / "out.hdf5"
    path.write_bytes(b"previous content")
    failing_create_dataset(monkeypatch, after, OSError("No space left on device"))
    with pytest.raises(DatasetError, match=r"cannot write demo_\d to .*No space left"):
        write_demos(path, demos, {}, np.random.default_rng(0))
    assert path.read_bytes() == b"previous content"
    assert list(tmp_path.iterdir()) == [path]


def test_error_while_finishing_cleans_up(
    tmp_path: Path, demos: list[Demo], monkeypatch: pytest.MonkeyPatch
) -> None:
    failing_create_dataset(monkeypatch, 13 * len(demos), OSError("quota exceeded"))
    with pytest.raises(DatasetError, match="cannot finish writing .*quota exceeded"):
        write_demos(tmp_path / "out.hdf5", demos, {}, np.random.default_rng(0))
    assert list(tmp_path.iterdir()) == []


def test_failed_rename_keeps_existing_file(
    tmp_path: Path, demos: list[Demo], monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "out.hdf5"
    path.write_bytes(b"previous content")

    def broken_replace(src: str, dst: str) -> None:
        raise OSError("rename failed")

    monkeypatch.setattr("demoforge.data.atomic.os.replace", broken_replace)
    with pytest.raises(DatasetError, match="rename failed"):
        write_demos(path, demos, {}, np.random.default_rng(0))
    assert path.read_bytes() == b"previous content"
    assert list(tmp_path.iterdir()) == [path]


def test_other_errors_mid_write_propagate_and_clean_up(
    tmp_path: Path, demos: list[Demo], monkeypatch: pytest.MonkeyPatch
) -> None:
    failing_create_dataset(monkeypatch, 7, KeyboardInterrupt())
    with pytest.raises(KeyboardInterrupt):
        write_demos(tmp_path / "out.hdf5", demos, {}, np.random.default_rng(0))
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_while_the_file_is_opened_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The window between creating the temporary file and entering the `with` block."""

    def interrupted(self: h5py.Group, name: str) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(h5py.Group, "create_group", interrupted)
    writer = DatasetWriter(tmp_path / "d.hdf5", {}, np.random.default_rng(0))
    with pytest.raises(KeyboardInterrupt), writer:
        pass  # pragma: no cover - never entered
    assert list(tmp_path.iterdir()) == []


def test_writer_commits_only_on_clean_exit(tmp_path: Path, demos: list[Demo]) -> None:
    path = tmp_path / "nested" / "out.hdf5"
    with DatasetWriter(path, {"robots": "Panda"}, np.random.default_rng(0)) as writer:
        assert writer.add(demos[0]) == "demo_0"
        assert writer.add(demos[1]) == "demo_1"
        assert not path.exists()
        assert len(list(path.parent.iterdir())) == 1  # the hidden temporary file
    assert list(path.parent.iterdir()) == [path]
    assert writer.n_demos == 2 and len(read_demo(path, 1)) == 5


def test_writer_discards_on_exception(tmp_path: Path, demos: list[Demo]) -> None:
    path = tmp_path / "out.hdf5"
    with pytest.raises(ValueError, match="stop"):
        with DatasetWriter(path, {}, np.random.default_rng(0)) as writer:
            writer.add(demos[0])
            raise ValueError("stop")
    assert list(tmp_path.iterdir()) == []


def test_writer_recovers_from_a_failed_add(
    tmp_path: Path, demos: list[Demo], monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "out.hdf5"
    with DatasetWriter(path, {}, np.random.default_rng(0)) as writer:
        with monkeypatch.context() as patch:
            failing_create_dataset(patch, 4, OSError("transient"))
            with pytest.raises(DatasetError, match="transient"):
                writer.add(demos[0])
        assert writer.add(demos[1]) == "demo_0"
    with h5py.File(path, "r") as f:
        assert list(f["data"].keys()) == ["demo_0"]
    np.testing.assert_array_equal(read_demo(path, 0).actions[:, 7], demos[1].actions[:, 7])


def test_writer_holds_no_demo(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    with DatasetWriter(tmp_path / "out.hdf5", {}, rng) as writer:
        demo = make_demo(rng, 5)
        ref = weakref.ref(demo)
        writer.add(demo)
        del demo
        gc.collect()
        assert ref() is None


def test_empty_writer_writes_nothing(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no demos were added"):
        write_demos(tmp_path / "out.hdf5", [], {}, np.random.default_rng(0))
    assert list(tmp_path.iterdir()) == []


def test_writer_rejects_mixed_tasks(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    mixed = [make_demo(rng, 3, task="stack"), make_demo(rng, 3, task="lift")]
    with pytest.raises(DatasetError, match="task 'lift' cannot go into .*task 'stack'"):
        write_demos(tmp_path / "out.hdf5", mixed, {}, rng)
    assert list(tmp_path.iterdir()) == []


def test_writer_rejects_bad_input(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    with pytest.raises(DatasetError, match="JSON-serialisable"):
        DatasetWriter(tmp_path / "out.hdf5", {"bad": object()}, rng)
    with pytest.raises(DatasetError, match="object name 'a/b' cannot be an HDF5 key"):
        write_demos(tmp_path / "out.hdf5", [make_demo(rng, 2, objects=("a/b",))], {}, rng)
    with pytest.raises(RuntimeError, match="outside its `with` block"):
        DatasetWriter(tmp_path / "out.hdf5", {}, rng).add(make_demo(rng, 2))
    with pytest.raises(ValueError, match="valid_fraction"):
        DatasetWriter(tmp_path / "out.hdf5", {}, rng, valid_fraction=1.0)
    assert list(tmp_path.iterdir()) == []


def test_write_text_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "a.json"
    write_text_atomic(path, "one")
    assert path.read_text() == "one"

    def broken_replace(src: str, dst: str) -> None:
        raise OSError("rename failed")

    monkeypatch.setattr("demoforge.data.atomic.os.replace", broken_replace)
    with pytest.raises(OSError, match="rename failed"):
        write_text_atomic(path, "two")
    assert path.read_text() == "one" and list(tmp_path.iterdir()) == [path]
