"""Bad dataset files: every failure is one DatasetError naming the file and the problem."""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from demoforge.data import dataset_summary, iter_demos, read_demo, write_demos
from demoforge.errors import DatasetError

from .factories import make_demo, write_mimicgen_source

READERS: dict[str, Callable[[Path], Any]] = {
    "read_demo": lambda path: read_demo(path, 0),
    "iter_demos": lambda path: list(iter_demos(path)),
    "dataset_summary": dataset_summary,
}
readers = pytest.mark.parametrize("reader", list(READERS.values()), ids=list(READERS))


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    path = tmp_path / "good.hdf5"
    rng = np.random.default_rng(0)
    write_demos(path, [make_demo(rng, 20, image_hw=(16, 16)) for _ in range(3)], {}, rng)
    return path


def named(path: Path, text: str) -> str:
    return re.escape(str(path)) + ".*" + text


@readers
def test_missing_file(tmp_path: Path, reader: Callable[[Path], Any]) -> None:
    path = tmp_path / "absent.hdf5"
    with pytest.raises(DatasetError, match=named(path, "not found")):
        reader(path)


@readers
def test_directory(tmp_path: Path, reader: Callable[[Path], Any]) -> None:
    with pytest.raises(DatasetError, match="is a directory"):
        reader(tmp_path)


@readers
def test_random_bytes(tmp_path: Path, reader: Callable[[Path], Any]) -> None:
    path = tmp_path / "noise.hdf5"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(DatasetError, match=named(path, "not a readable HDF5 file")):
        reader(path)


@readers
@pytest.mark.parametrize("fraction", [0.02, 0.5, 0.97])
def test_truncated_file(
    tmp_path: Path, dataset: Path, reader: Callable[[Path], Any], fraction: float
) -> None:
    path = tmp_path / "truncated.hdf5"
    content = dataset.read_bytes()
    path.write_bytes(content[: int(len(content) * fraction)])
    with pytest.raises(DatasetError, match=re.escape(str(path))):
        reader(path)


@pytest.mark.parametrize(("start", "stop"), [(0.1, 0.2), (0.3, 0.7), (0.5, 0.9), (0.8, 1.0)])
def test_corrupted_bytes_never_leak_h5py_errors(
    tmp_path: Path, dataset: Path, start: float, stop: float
) -> None:
    content = bytearray(dataset.read_bytes())
    lo, hi = int(len(content) * start), int(len(content) * stop)
    content[lo:hi] = np.random.default_rng(0).bytes(hi - lo)
    path = tmp_path / "corrupt.hdf5"
    path.write_bytes(bytes(content))
    for reader in READERS.values():
        try:
            reader(path)
        except DatasetError as error:
            assert str(path) in str(error)


def test_reflection_is_not_a_pose(dataset: Path) -> None:
    with h5py.File(dataset, "a") as f:
        f["data/demo_0/datagen_info/object_poses/cube"][2, :3, :3] = -np.eye(3)
    with pytest.raises(DatasetError, match="object_poses/cube at step 2 is not a rotation"):
        read_demo(dataset, 0)


@readers
def test_no_data_group(tmp_path: Path, reader: Callable[[Path], Any]) -> None:
    path = tmp_path / "other.hdf5"
    with h5py.File(path, "w") as f:
        f.create_dataset("something", data=np.zeros(3))
    with pytest.raises(DatasetError, match=named(path, "has no 'data' group")):
        reader(path)


@readers
def test_no_env_args(tmp_path: Path, dataset: Path, reader: Callable[[Path], Any]) -> None:
    with h5py.File(dataset, "a") as f:
        del f["data"].attrs["env_args"]
    with pytest.raises(DatasetError, match=named(dataset, "no 'env_args' attribute")):
        reader(dataset)


NOT_A_SCENE = "demo 'demo_0' cannot be read"


@pytest.mark.parametrize(
    ("group", "attr", "value", "pattern"),
    [
        ("data", "env_args", "{not json", "env_args"),
        ("data", "env_args", json.dumps({"type": 2}), "env_args"),
        *(
            ("data/demo_0", "scene", scene, NOT_A_SCENE)
            for scene in ("{broken", '["a"]', '{"task": "t", "objects": [1, 2]}', "7", "[" * 10**5)
        ),
    ],
)
def test_attributes_that_are_not_what_they_should_be(
    dataset: Path, group: str, attr: str, value: str, pattern: str
) -> None:
    with h5py.File(dataset, "a") as f:
        f[group].attrs[attr] = value
    with pytest.raises(DatasetError, match=pattern):
        read_demo(dataset, 0)


def test_demo_without_datagen_info(dataset: Path) -> None:
    with h5py.File(dataset, "a") as f:
        del f["data/demo_1/datagen_info"]
    assert len(read_demo(dataset, 0)) == 20
    with pytest.raises(DatasetError, match=named(dataset, "demo 'demo_1' has no 'datagen_info'")):
        read_demo(dataset, 1)
    with pytest.raises(DatasetError, match="demo 'demo_1' has no 'datagen_info'"):
        list(iter_demos(dataset))


@pytest.mark.parametrize("key", ["eef_pose", "target_pose", "gripper_action", "object_poses/cube"])
def test_demo_missing_datagen_dataset(dataset: Path, key: str) -> None:
    with h5py.File(dataset, "a") as f:
        del f[f"data/demo_0/datagen_info/{key}"]
    with pytest.raises(DatasetError, match=f"demo 'demo_0' has no dataset '{key}'"):
        read_demo(dataset, 0)


DEMO_DATASETS = (
    "actions", "obs/robot0_eef_pos", "obs/robot0_eef_quat", "obs/robot0_gripper_qpos",
    "obs/object", "datagen_info/eef_pose", "datagen_info/target_pose",
    "datagen_info/gripper_action", "datagen_info/object_poses/cube", "rewards", "dones",
)  # fmt: skip


@readers
@pytest.mark.parametrize("key", DEMO_DATASETS)
def test_every_dataset_a_demo_must_have_is_checked_on_opening(
    dataset: Path, key: str, reader: Callable[[Path], Any]
) -> None:
    with h5py.File(dataset, "a") as f:
        del f[f"data/demo_0/{key}"]
    first, _, rest = key.partition("/")  # named within its top group, as every read names it
    folder, name = ("/data/demo_0/" + first, rest) if rest else ("/data/demo_0", key)
    with pytest.raises(DatasetError) as raised:
        reader(dataset)
    message = str(raised.value)
    assert "\n" not in message and str(dataset) in message
    assert f"demo 'demo_0' has no dataset '{name}' (in group '{folder}')" in message


def test_a_mimicgen_source_must_have_its_actions(tmp_path: Path) -> None:
    path = tmp_path / "source.hdf5"
    write_mimicgen_source(path, np.random.default_rng(3))
    with h5py.File(path, "a") as f:
        del f["data/demo_0/actions"]
    with pytest.raises(DatasetError, match="demo 'demo_0' has no dataset 'actions'"):
        dataset_summary(path)


def test_bad_pose_values(dataset: Path) -> None:
    with h5py.File(dataset, "a") as f:
        f["data/demo_0/datagen_info/eef_pose"][3, 0, 0] = np.nan
        del f["data/demo_1/datagen_info/target_pose"]
        f["data/demo_1/datagen_info"].create_dataset("target_pose", data=np.zeros((20, 7)))
    with pytest.raises(DatasetError, match="eef_pose contains NaN"):
        read_demo(dataset, 0)
    with pytest.raises(DatasetError, match=r"target_pose must be \(T, 4, 4\), got \(20, 7\)"):
        read_demo(dataset, 1)


def test_inconsistent_lengths(dataset: Path) -> None:
    with h5py.File(dataset, "a") as f:
        del f["data/demo_0/datagen_info/gripper_action"]
        f["data/demo_0/datagen_info"].create_dataset("gripper_action", data=np.ones((19, 1)))
        f["data/demo_1"].attrs["num_samples"] = 21
    with pytest.raises(DatasetError, match=named(dataset, "demo 'demo_0' cannot be read")):
        read_demo(dataset, 0)
    with pytest.raises(DatasetError, match="num_samples is 21 but the data has 20"):
        read_demo(dataset, 1)


@pytest.mark.parametrize("index", [3, 17, -1])
def test_index_out_of_range(dataset: Path, index: int) -> None:
    message = f"demo index {index} is out of range, the file has 3 demos; valid indices are 0..2"
    with pytest.raises(DatasetError, match=named(dataset, re.escape(message))):
        read_demo(dataset, index)


def test_index_into_empty_data(tmp_path: Path) -> None:
    path = tmp_path / "empty.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("data").attrs["env_args"] = json.dumps({"env_name": "stack"})
    with pytest.raises(DatasetError, match="demo index 0 is out of range, the file has 0 demos$"):
        read_demo(path, 0)
    assert dataset_summary(path).n_demos == 0


def test_an_array_declared_too_large_is_refused_before_it_is_read(tmp_path: Path) -> None:
    path = tmp_path / "bomb.hdf5"
    rng = np.random.default_rng(0)
    write_demos(path, [make_demo(rng, 20)], {}, rng)
    with h5py.File(path, "a") as f:  # (1e8, 4, 4) float64, 12 GiB, in a file of a few KB
        info = f["data/demo_0/datagen_info"]
        del info["eef_pose"]
        info.create_dataset("eef_pose", shape=(10**8, 4, 4), dtype="f8", chunks=(1024, 4, 4))
    assert path.stat().st_size < 200_000
    with pytest.raises(DatasetError, match=r"eef_pose declares \(100000000, 4, 4\) float64"):
        read_demo(path, 0)


def test_deeply_nested_attributes_are_dataset_errors(dataset: Path) -> None:
    with h5py.File(dataset, "a") as f:
        f["data/demo_1"].attrs["object_names"] = "[" * 100_000
        f["data"].attrs["env_args"] = '{"env_name": ' * 100_000
    with pytest.raises(DatasetError, match="'env_args' is not valid JSON"):
        dataset_summary(dataset)
    with h5py.File(dataset, "a") as f:
        f["data"].attrs["env_args"] = json.dumps({"env_name": "stack"})
    with pytest.raises(DatasetError, match="nested too deeply"):
        dataset_summary(dataset)


@pytest.mark.parametrize(
    ("key", "named"),
    [
        ("actions", "actions and datagen_info/target_pose"),
        ("obs/object", "obs/object and datagen_info/object_poses/cube"),
        ("obs/robot0_eef_pos", "robot0_eef_pos and _quat and datagen_info/eef_pose"),
    ],
)
def test_a_demo_whose_two_records_of_a_pose_disagree_is_refused(
    dataset: Path, key: str, named: str
) -> None:
    """Ours reads the exact datasets; an edit to one of the two copies is not silently lost."""
    with h5py.File(dataset, "a") as f:
        f[f"data/demo_0/{key}"][5:, 0] += 0.01
    with pytest.raises(DatasetError, match=f"{named} disagree from step 5 on"):
        read_demo(dataset, 0)
