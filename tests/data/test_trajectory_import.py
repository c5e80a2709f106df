"""CSV trajectory import: parsing, validation messages, and time rescaling to a step budget."""

from __future__ import annotations

import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from demoforge.data import ImportedTrajectory, load_trajectory_csv, resample_to_steps
from demoforge.errors import TrajectoryImportError

from .factories import same_rotations


def write_csv(tmp_path: Path, text: str, name: str = "traj.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_reads_columns_in_any_order_and_ignores_extras(tmp_path: Path) -> None:
    path = write_csv(
        tmp_path,
        " Gripper ,qw,x,note,y,z,qx,qy,T,qz\n"
        "-1,1,0.1,a,0.2,0.3,0,0,0.0,0\n"
        "\n"
        "0.5,2,0.2,b,0.3,0.4,0,0,0.5,2\n",
    )
    traj = load_trajectory_csv(path)
    np.testing.assert_array_equal(traj.times, [0.0, 0.5])
    np.testing.assert_allclose(traj.poses[:, :3], [[0.1, 0.2, 0.3], [0.2, 0.3, 0.4]])
    s = np.sqrt(0.5)
    np.testing.assert_allclose(traj.poses[:, 3:], [[0, 0, 0, 1], [0, 0, s, s]])  # normalised
    np.testing.assert_array_equal(traj.gripper_commands, [-1.0, 0.5])
    assert len(traj) == 2 and traj.duration == 0.5
    assert not traj.poses.flags.writeable


def test_default_quat_without_quaternion_columns(tmp_path: Path) -> None:
    path = write_csv(tmp_path, "t,x,y,z,gripper\n0,0,0,0,-1\n1,1,0,0,1\n")
    np.testing.assert_array_equal(load_trajectory_csv(path).poses[:, 3:], [[0, 0, 0, 1]] * 2)
    flipped = load_trajectory_csv(path, default_quat=[2.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(flipped.poses[:, 3:], [[1, 0, 0, 0]] * 2)
    with pytest.raises(ValueError, match="default_quat"):
        load_trajectory_csv(path, default_quat=[0, 0, 0])


def test_gripper_width_mode(tmp_path: Path) -> None:
    path = write_csv(
        tmp_path,
        "t,x,y,z,gripper\n0,0,0,0,0.08\n1,0,0,0,0.04\n2,0,0,0,0\n3,0,0,0,0.1\n4,0,0,0,-0.01\n",
    )
    traj = load_trajectory_csv(path, gripper_width=True)
    np.testing.assert_allclose(traj.gripper_commands, [-1.0, 0.0, 1.0, -1.0, 1.0])
    wide = load_trajectory_csv(path, gripper_width=True, max_gripper_width=0.1)
    np.testing.assert_allclose(wide.gripper_commands, [-0.6, 0.2, 1.0, -1.0, 1.0])
    as_commands = load_trajectory_csv(path)
    np.testing.assert_array_equal(as_commands.gripper_commands, [0.08, 0.04, 0, 0.1, -0.01])
    with pytest.raises(ValueError, match="max_gripper_width"):
        load_trajectory_csv(path, gripper_width=True, max_gripper_width=0.0)


BAD_FILES = [
    (
        "t,x,y,z,gripper\n0,0,0,0,-1\n1,0,nan,0,-1\n",
        r"line 3, column 'y': value 'nan' is not finite",
    ),
    ("t,x,y,z,gripper\n0,0,0,inf,-1\n", r"line 2, column 'z': value 'inf' is not finite"),
    ("t,x,y,z,gripper\n0,abc,0,0,-1\n", r"line 2, column 'x': 'abc' is not a number"),
    ("t,x,y,z,gripper\n0,,0,0,-1\n", r"line 2, column 'x': '' is not a number"),
    (
        "t,x,y,speed\n0,0,0,1\n",
        r"missing required column\(s\) z, gripper; found columns: t, x, y, speed",
    ),
    ("t,x,y,z,gripper\n", r"has a header but no data rows"),
    ("", r"is empty; expected a header row with columns t, x, y, z, gripper"),
    ("\n \n", r"is empty"),
    (
        "t,x,y,z,gripper\n0,0,0,0,-1\n1,0,0,0,-1\n1,0,0,0,-1\n",
        r"line 4, column 't': times must be strictly increasing, got t=1 after t=1 on line 3",
    ),
    ("t,x,y,z,gripper\n1,0,0,0,-1\n0,0,0,0,-1\n", r"line 3, column 't': times must be strictly"),
    (
        "t,x,y,z,gripper\n0,0,0,0,-1\n1,0,0,0,1.5\n",
        r"line 3, column 'gripper': command 1.5 is outside \[-1, 1\] .*gripper_width=True",
    ),
    (
        "t,x,y,z,gripper,qx,qy,qz,qw\n0,0,0,0,-1,0,0,0,0\n",
        r"line 2: quaternion \(qx, qy, qz, qw\) has zero norm",
    ),
    ("t,x,y,z,gripper,qx,qy\n0,0,0,0,-1,0,0\n", r"quaternion column\(s\) qx, qy but not qz, qw"),
    ("t,x,y,z,gripper\n0,0,0,0\n", r"line 2: 4 fields but the header has 5 columns"),
    ("t,x,y,z,gripper,x\n0,0,0,0,-1,0\n", r"column 'x' appears more than once"),
]


@pytest.mark.parametrize(("text", "message"), BAD_FILES)
def test_bad_files(tmp_path: Path, text: str, message: str) -> None:
    path = write_csv(tmp_path, text)
    with pytest.raises(
        TrajectoryImportError, match=str(path).replace("\\", "\\\\") + ".*" + message
    ):
        load_trajectory_csv(path)


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(TrajectoryImportError, match="trajectory file not found: .*absent.csv"):
        load_trajectory_csv(tmp_path / "absent.csv")
    (tmp_path / "binary.csv").write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(TrajectoryImportError, match="cannot read trajectory file .*binary.csv"):
        load_trajectory_csv(tmp_path / "binary.csv")


def trajectory(
    times: list[float], positions: list[list[float]], quats: list[list[float]], gripper: list[float]
) -> ImportedTrajectory:
    return ImportedTrajectory(
        times=np.array(times),
        poses=np.concatenate([positions, quats], axis=1),
        gripper_commands=np.array(gripper),
    )


def test_resample_interpolates_over_normalised_time() -> None:
    half_turn = Rotation.from_euler("z", 90, degrees=True).as_quat()
    traj = trajectory(
        [2.0, 3.0, 12.0],
        [[0, 0, 0], [1, 0, 0], [1, 9, 0]],
        [[0, 0, 0, 1], [0, 0, 0, 1], half_turn.tolist()],
        [-1, -1, 1],
    )
    actions = resample_to_steps(traj, 11)
    assert actions.shape == (11, 8)
    np.testing.assert_allclose(actions[0, :3], [0, 0, 0])
    np.testing.assert_allclose(actions[1, :3], [1, 0, 0])  # t = 3 is normalised time 0.1
    np.testing.assert_allclose(actions[6, :3], [1, 5, 0])
    np.testing.assert_allclose(actions[-1, :3], [1, 9, 0])
    angle = Rotation.from_quat(actions[6, 3:7]).as_euler("xyz", degrees=True)
    np.testing.assert_allclose(angle, [0, 0, 50], atol=1e-9)  # slerp, 5/9 of the way
    assert same_rotations(actions[-1, 3:7], half_turn)


def test_resample_gripper_is_a_step_function() -> None:
    traj = trajectory([0, 1, 2, 3], [[0, 0, 0]] * 4, [[0, 0, 0, 1]] * 4, [-1, -0.5, 1, 1])
    gripper = resample_to_steps(traj, 41)[:, 7]  # step k is at t = 3k / 40
    np.testing.assert_array_equal(gripper[:14], -1.0)  # t < 1
    np.testing.assert_array_equal(gripper[14:27], -0.5)  # 1 <= t < 2
    np.testing.assert_array_equal(gripper[27:], 1.0)


def test_resample_keeps_quaternion_signs_continuous() -> None:
    q = Rotation.from_euler("z", [[0], [170], [340]], degrees=True).as_quat()
    q[1] *= -1  # same rotation, opposite sign
    traj = trajectory([0, 1, 2], [[0, 0, 0]] * 3, q.tolist(), [-1, -1, -1])
    quats = resample_to_steps(traj, 50)[:, 3:7]
    np.testing.assert_allclose(quats[0], q[0])
    assert np.all(np.sum(quats[1:] * quats[:-1], axis=1) > 0.9)


def test_resample_edge_cases() -> None:
    single = trajectory([0.0], [[1, 2, 3]], [[0, 0, 0, 1]], [1.0])
    np.testing.assert_array_equal(resample_to_steps(single, 3), [[1, 2, 3, 0, 0, 0, 1, 1]] * 3)
    with pytest.raises(ValueError, match="n_steps must be at least 2"):
        resample_to_steps(single, 1)


@settings(max_examples=40, deadline=None)
@given(
    n_samples=st.integers(2, 30),
    n_steps=st.integers(2, 200),
    seed=st.integers(0, 2**16),
)
def test_resample_properties(n_samples: int, n_steps: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.01, 1.0, size=n_samples))
    quats = rng.normal(size=(n_samples, 4))
    traj = ImportedTrajectory(
        times=times,
        poses=np.concatenate(
            [
                rng.uniform(-1, 1, (n_samples, 3)),
                quats / np.linalg.norm(quats, axis=1, keepdims=True),
            ],
            axis=1,
        ),
        gripper_commands=rng.choice([-1.0, 1.0], size=n_samples),
    )
    actions = resample_to_steps(traj, n_steps)
    assert actions.shape == (n_steps, 8) and np.all(np.isfinite(actions))
    np.testing.assert_allclose(actions[[0, -1], :3], traj.poses[[0, -1], :3], atol=1e-12)
    assert same_rotations(actions[[0, -1], 3:7], traj.poses[[0, -1], 3:], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(actions[:, 3:7], axis=1), 1.0)
    assert actions[0, 7] == traj.gripper_commands[0] and actions[-1, 7] == traj.gripper_commands[-1]
    assert set(actions[:, 7]) <= set(traj.gripper_commands)
    lo, hi = traj.poses[:, :3].min(axis=0), traj.poses[:, :3].max(axis=0)
    assert np.all(actions[:, :3] >= lo - 1e-12) and np.all(actions[:, :3] <= hi + 1e-12)


def test_a_million_rows_are_refused_without_reading_them_all(tmp_path: Path) -> None:
    path = tmp_path / "huge.csv"
    path.write_text("t,x,y,z,gripper\n" + "".join(f"{i},0.1,0.2,0.3,1\n" for i in range(10**6)))
    tracemalloc.start()
    start = time.perf_counter()
    with pytest.raises(TrajectoryImportError, match="more than 100000 samples"):
        load_trajectory_csv(path)
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert seconds < 5.0 and peak < 200 * 2**20  # was 21 s and 855 MB, reading all of it
