from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from demoforge.core import Demo, Pose, Scene

finite = st.floats(-2.0, 2.0, allow_nan=False)
quats = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1)
poses = st.builds(
    lambda p, q: Pose.from_pos_quat([*p, *q]), st.lists(finite, min_size=3, max_size=3), quats
)


@given(poses, poses)
def test_group_axioms(a: Pose, b: Pose) -> None:
    assert (a @ a.inv()).isclose(Pose.identity(), atol_m=1e-9, atol_rad=1e-7)
    np.testing.assert_allclose((a @ b).as_matrix(), a.as_matrix() @ b.as_matrix(), atol=1e-9)
    assert Pose.from_matrix(a.as_matrix()).isclose(a, atol_m=1e-12, atol_rad=1e-7)


@given(poses)
def test_quaternion_conventions_round_trip(a: Pose) -> None:
    wxyz = a.as_quat(scalar_first=True)
    np.testing.assert_allclose(wxyz[[1, 2, 3, 0]], a.as_quat())
    assert Pose.from_pos_quat(a.as_pos_quat(scalar_first=True), scalar_first=True).isclose(
        a, atol_rad=1e-7
    )


def test_bad_poses_are_refused() -> None:
    with pytest.raises(ValueError, match="3 elements"):
        Pose(np.zeros(4), Rotation.identity())
    with pytest.raises(ValueError, match="finite"):
        Pose.from_position([0, np.nan, 0])
    with pytest.raises(ValueError, match="non-zero"):
        Pose.from_pos_quat([0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="last row"):
        Pose.from_matrix(np.ones((4, 4)))


def _demo(n: int = 5, **overrides: object) -> Demo:
    fields: dict[str, object] = dict(
        task="stack",
        scene=Scene("stack", {"blue_block": Pose.identity()}),
        eef_poses=np.tile([0, 0, 0, 0, 0, 0, 1.0], (n, 1)),
        gripper_widths=np.zeros(n),
        actions=np.tile([0, 0, 0, 0, 0, 0, 1.0, -1.0], (n, 1)),
        object_poses={"blue_block": np.tile([0, 0, 0, 0, 0, 0, 1.0], (n, 1))},
    )
    fields.update(overrides)
    return Demo(**fields)  # type: ignore[arg-type]


def test_demo_is_read_only_and_checks_lengths() -> None:
    demo = _demo()
    with pytest.raises(ValueError):
        demo.actions[0, 0] = 1.0
    assert demo.observation(2).object_poses["blue_block"].isclose(Pose.identity())
    with pytest.raises(ValueError, match="actions has 4 steps but eef_poses has 5"):
        _demo(actions=np.zeros((4, 8)))
    with pytest.raises(ValueError, match="NaN"):
        _demo(gripper_widths=np.zeros(5), actions=np.full((5, 8), np.nan))


def test_scene_json_round_trip() -> None:
    scene = Scene(
        "stack", {"a": Pose.from_pos_quat([1, 2, 3, 0, 0, 1, 0])}, params={"flipped": True}, seed=4
    )
    back = Scene.from_json(scene.to_json())
    assert back.task == "stack" and back.seed == 4 and back.params["flipped"] is True
    assert back.object_poses["a"].isclose(scene.object_poses["a"])


@given(poses)
def test_a_scene_reads_back_from_its_json_to_the_bit(pose: Pose) -> None:
    scene = Scene("stack", {"a": pose}).storable()
    stored = scene.object_poses["a"]
    assert stored.isclose(pose, atol_m=0.0, atol_rad=1e-15)  # moved by an ulp or two at most
    back = Scene.from_json(scene.to_json()).object_poses["a"]
    np.testing.assert_array_equal(back.as_pos_quat(), stored.as_pos_quat())
    np.testing.assert_array_equal(stored.storable().as_pos_quat(), stored.as_pos_quat())


def test_demo_pickles_for_worker_processes() -> None:
    import pickle

    demo = _demo()
    back = pickle.loads(pickle.dumps(demo))
    np.testing.assert_array_equal(back.actions, demo.actions)
    assert back.scene.object_poses["blue_block"].isclose(Pose.identity())
