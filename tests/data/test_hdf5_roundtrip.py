"""Dataset files: write -> read round trips, the on-disk layout, MimicGen sources, summaries."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from demoforge.core.demo import Demo
from demoforge.data import dataset_summary, hdf5_layout, iter_demos, read_demo, write_demos

from .factories import TASK, make_demo, matrices, same_rotations, write_mimicgen_source

ENV_KWARGS = {"robots": "Panda", "control_freq": 20, "camera_names": ["agentview"]}


def assert_same_demo(read: Demo, original: Demo) -> None:
    """Our own demos read back to the bit: a replay of a read demo repeats the run that wrote it."""
    assert read.task == original.task
    assert len(read) == len(original)
    np.testing.assert_array_equal(read.eef_poses, original.eef_poses)
    np.testing.assert_array_equal(read.gripper_widths, original.gripper_widths)
    np.testing.assert_array_equal(read.actions, original.actions)
    assert read.object_names == original.object_names
    for name in original.object_names:
        np.testing.assert_array_equal(read.object_poses[name], original.object_poses[name])
    assert set(read.images) == set(original.images)
    for cam, frames in original.images.items():
        np.testing.assert_array_equal(read.images[cam], frames)
    assert read.scene.to_json() == original.scene.to_json()
    assert read.success == original.success
    assert read.source == original.source


def test_round_trip_with_images(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    demos = [
        make_demo(rng, 10, cameras=("agentview", "wrist"), success=True, source="generated"),
        make_demo(rng, 7, success=False, source="source"),
        make_demo(rng, 1, objects=(), cameras=(), success=None, source="import"),
    ]
    path = tmp_path / "out.hdf5"
    assert write_demos(path, demos, ENV_KWARGS, np.random.default_rng(1)) == 3
    for i, original in enumerate(demos):
        assert_same_demo(read_demo(path, i), original)
    for read, original in zip(iter_demos(path), demos, strict=True):
        assert_same_demo(read, original)


def test_file_has_the_documented_layout(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    demos = [make_demo(rng, 5 + i, success=i != 1) for i in range(3)]
    path = tmp_path / "out.hdf5"
    write_demos(path, demos, ENV_KWARGS, np.random.default_rng(0))
    with h5py.File(path, "r") as f:
        assert set(f.keys()) == {"data", "mask"}
        data = f["data"]
        assert int(data.attrs["total"]) == 5 + 6 + 7
        assert json.loads(data.attrs["env_args"]) == {
            "env_name": TASK,
            "type": 2,
            "env_kwargs": ENV_KWARGS,
        }
        assert sorted(data.keys()) == ["demo_0", "demo_1", "demo_2"]
        for i, demo in enumerate(demos):
            g = data[f"demo_{i}"]
            n = len(demo)
            assert set(g.keys()) == {"actions", "obs", "datagen_info", "rewards", "dones"}
            assert int(g.attrs["num_samples"]) == n
            assert g.attrs["scene"] == demo.scene.to_json()
            assert bool(g.attrs["success"]) is (i != 1)
            assert g.attrs["source"] == "generated"
            assert json.loads(g.attrs["object_names"]) == ["cube", "target"]
            expected = {
                "actions": ((n, 8), np.float64),
                "obs/robot0_eef_pos": ((n, 3), np.float64),
                "obs/robot0_eef_quat": ((n, 4), np.float64),
                "obs/robot0_gripper_qpos": ((n, 2), np.float64),
                "obs/object": ((n, 14), np.float64),
                "obs/agentview_image": ((n, 6, 8, 3), np.uint8),
                "datagen_info/eef_pose": ((n, 4, 4), np.float64),
                "datagen_info/target_pose": ((n, 4, 4), np.float64),
                "datagen_info/gripper_action": ((n, 1), np.float64),
                "datagen_info/object_poses/cube": ((n, 4, 4), np.float64),
                "datagen_info/object_poses/target": ((n, 4, 4), np.float64),
                "rewards": ((n,), np.float64),
            }
            for key, (shape, dtype) in expected.items():
                assert g[key].shape == shape, key
                assert g[key].dtype == dtype, key
            assert set(g["obs"].keys()) == {k[4:] for k in expected if k.startswith("obs/")}
            image = g["obs/agentview_image"]
            assert image.compression == "gzip"
            assert image.chunks == (1, 6, 8, 3)
            np.testing.assert_array_equal(g["actions"][()], demo.actions)
            np.testing.assert_array_equal(g["obs/robot0_eef_quat"][()], demo.eef_poses[:, 3:])
            np.testing.assert_allclose(
                g["obs/robot0_gripper_qpos"][()], np.stack([demo.gripper_widths / 2] * 2, axis=1)
            )
            flat = np.concatenate([demo.object_poses["cube"], demo.object_poses["target"]], axis=1)
            np.testing.assert_array_equal(g["obs/object"][()], flat)
            np.testing.assert_allclose(
                g["datagen_info/target_pose"][()], matrices(demo.actions[:, :7]), atol=1e-12
            )
            np.testing.assert_array_equal(
                g["datagen_info/gripper_action"][()][:, 0], demo.actions[:, 7]
            )
            rewards, dones = g["rewards"][()], g["dones"][()]
            assert rewards[-1] == (1.0 if i != 1 else 0.0) and not rewards[:-1].any()
            assert dones[-1] == 1 and not dones[:-1].any()
        masks = f["mask"]
        assert set(masks.keys()) == {"successful", "train", "valid"}
        for key in masks:
            assert masks[key].dtype.kind == "S"
        assert list(masks["successful"][()]) == [b"demo_0", b"demo_2"]
        train, valid = set(masks["train"][()]), set(masks["valid"][()])
        assert train | valid == {b"demo_0", b"demo_1", b"demo_2"} and not train & valid


def split(path: Path) -> tuple[list[bytes], list[bytes]]:
    with h5py.File(path, "r") as f:
        return list(f["mask/train"][()]), list(f["mask/valid"][()])


@pytest.mark.parametrize(("n", "n_valid"), [(1, 0), (9, 0), (10, 1), (25, 2)])
def test_train_valid_split_is_90_10_and_seeded(tmp_path: Path, n: int, n_valid: int) -> None:
    rng = np.random.default_rng(3)
    demos = [make_demo(rng, 2, objects=(), cameras=()) for _ in range(n)]
    paths = [tmp_path / f"{k}.hdf5" for k in range(3)]
    for path, seed in zip(paths, (5, 5, 6), strict=True):
        write_demos(path, demos, {}, np.random.default_rng(seed))
    train, valid = split(paths[0])
    assert len(valid) == n_valid and len(train) == n - n_valid >= 1
    assert split(paths[1]) == (train, valid)
    if n == 25:
        assert split(paths[2]) != (train, valid)


def test_iter_demos_is_lazy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(4)
    path = tmp_path / "out.hdf5"
    write_demos(path, [make_demo(rng, 3, cameras=()) for _ in range(4)], {}, rng)
    decoded: list[str] = []
    original = hdf5_layout.read_demo_group

    def counting(group: h5py.Group, env_name: str, where: str) -> Demo:
        decoded.append(group.name)
        return original(group, env_name, where)

    monkeypatch.setattr(hdf5_layout, "read_demo_group", counting)
    demos = iter_demos(path)
    assert decoded == []
    next(demos)
    assert decoded == ["/data/demo_0"]
    assert len(list(demos)) == 3


def test_mimicgen_source_file_reads_absolute_actions(tmp_path: Path) -> None:
    path = tmp_path / "source.hdf5"
    truth = write_mimicgen_source(path, np.random.default_rng(5))["demo_0"]
    demo = read_demo(path, 0)
    assert demo.task == "Stack_D0" and demo.scene.task == "Stack_D0"
    assert demo.success is None and demo.source == "mimicgen"
    assert demo.actions.shape == (9, 8)
    np.testing.assert_allclose(demo.actions[:, :3], truth["target"][:, :3], atol=1e-12)
    assert same_rotations(demo.actions[:, 3:7], truth["target"][:, 3:])
    np.testing.assert_array_equal(demo.actions[:, 7], truth["gripper"][:, 0])
    np.testing.assert_allclose(demo.eef_poses[:, :3], truth["eef"][:, :3], atol=1e-12)
    assert same_rotations(demo.eef_poses[:, 3:], truth["eef"][:, 3:])
    np.testing.assert_allclose(demo.gripper_widths, truth["widths"], atol=1e-15)
    assert demo.object_names == ("cubeA", "cubeB")
    assert same_rotations(demo.object_poses["cubeB"][:, 3:], truth["cubeB"][:, 3:])
    first = demo.scene.object_poses["cubeA"]
    np.testing.assert_allclose(first.position, truth["cubeA"][0, :3], atol=1e-12)
    assert same_rotations(first.as_quat(), truth["cubeA"][0, 3:])
    assert demo.images["agentview"].shape == (9, 4, 4, 3)


def test_mimicgen_source_without_gripper_qpos_uses_commands(tmp_path: Path) -> None:
    path = tmp_path / "source.hdf5"
    truth = write_mimicgen_source(path, np.random.default_rng(6), with_gripper_qpos=False)
    demo = read_demo(path, 0)
    expected = np.where(truth["demo_0"]["gripper"][:, 0] > 0, 0.0, 0.08)
    np.testing.assert_array_equal(demo.gripper_widths, expected)


def test_demos_are_ordered_by_index_not_name(tmp_path: Path) -> None:
    path = tmp_path / "source.hdf5"
    truth = write_mimicgen_source(
        path, np.random.default_rng(7), demo_keys=("demo_10", "demo_2", "demo_1")
    )
    got = [demo.eef_poses[0, :3] for demo in iter_demos(path)]
    for key, position in zip(("demo_1", "demo_2", "demo_10"), got, strict=True):
        np.testing.assert_allclose(position, truth[key]["eef"][0, :3], atol=1e-12)
    np.testing.assert_allclose(read_demo(path, 2).eef_poses[0, :3], truth["demo_10"]["eef"][0, :3])


def test_dataset_summary(tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    demos = [make_demo(rng, 4, success=True), make_demo(rng, 6, success=False, source="source")]
    path = tmp_path / "out.hdf5"
    write_demos(path, demos, ENV_KWARGS, rng)
    summary = dataset_summary(path)
    assert summary.path == path and summary.env_name == TASK
    assert (summary.n_demos, summary.total_steps, summary.n_successful) == (2, 10, 1)
    assert [tuple(r) for r in summary.demos] == [
        ("demo_0", 4, True, "generated"),
        ("demo_1", 6, False, "source"),
    ]
    assert summary.object_names == ("cube", "target")
    assert summary.cameras == ("agentview",)
    assert summary.obs_keys == (
        "agentview_image",
        "object",
        "robot0_eef_pos",
        "robot0_eef_quat",
        "robot0_gripper_qpos",
    )


def test_dataset_summary_of_mimicgen_source(tmp_path: Path) -> None:
    path = tmp_path / "source.hdf5"
    write_mimicgen_source(path, np.random.default_rng(9), demo_keys=("demo_0", "demo_1"))
    summary = dataset_summary(path)
    assert summary.env_name == "Stack_D0"
    assert [tuple(r) for r in summary.demos] == [
        ("demo_0", 9, None, "mimicgen"),
        ("demo_1", 9, None, "mimicgen"),
    ]
    assert summary.object_names == ("cubeA", "cubeB") and summary.cameras == ("agentview",)
