"""Observation layout, action codec, delta actions and normalisation: round trips."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoforge.core import Observation, Pose
from demoforge.errors import UnknownTaskError
from demoforge.policy.act.config import ACTConfig
from demoforge.policy.config import RotationRepr
from demoforge.policy.errors import PolicyError
from demoforge.policy.features import (
    ActionCodec,
    ObsLayout,
    delta_action,
    delta_actions,
    quat_from_rot6d,
    rot6d_from_quat,
)
from demoforge.policy.normalize import DeltaScale, Normalizer


def _random_actions(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    quats = Rotation.random(n, random_state=seed).as_quat(canonical=True)
    return np.concatenate(
        [rng.uniform(-0.3, 0.3, (n, 3)), quats, rng.choice([-1.0, 1.0], (n, 1))], axis=1
    )


def _same_rotation(q1: np.ndarray, q2: np.ndarray) -> bool:
    return bool(np.allclose(np.abs(np.sum(q1 * q2, axis=-1)), 1.0, atol=1e-9))


def test_rot6d_round_trip() -> None:
    quats = Rotation.random(50, random_state=1).as_quat()
    assert _same_rotation(quat_from_rot6d(rot6d_from_quat(quats)), quats)


def test_rot6d_gram_schmidt_repairs_and_never_nans() -> None:
    six = rot6d_from_quat(Rotation.random(5, random_state=2).as_quat())
    noisy = 3.0 * six + 0.01
    assert np.all(np.isfinite(quat_from_rot6d(noisy)))
    degenerate = np.array([[0.0, 0, 0, 0, 0, 0], [1.0, 0, 0, 2.0, 0, 0], [0, 0, 1.0, 0, 0, 1.0]])
    quats = quat_from_rot6d(degenerate)
    assert np.all(np.isfinite(quats))
    assert np.allclose(np.linalg.norm(quats, axis=1), 1.0)


@pytest.mark.parametrize("rotation", list(RotationRepr))
def test_action_codec_round_trip(rotation: RotationRepr) -> None:
    actions = _random_actions(40)
    codec = ActionCodec.fitted(rotation, actions)
    encoded = codec.encode(actions)
    assert encoded.shape == (40, codec.dim) and codec.dim == 4 + rotation.dim
    decoded = codec.decode(encoded)
    assert np.allclose(decoded[:, :3], actions[:, :3])
    assert _same_rotation(decoded[:, 3:7], actions[:, 3:7])
    assert np.array_equal(decoded[:, 7], actions[:, 7])
    assert ActionCodec.from_dict(codec.to_dict()) == codec


def test_quat_codec_puts_quaternions_on_one_hemisphere() -> None:
    # the panda's pointing-down goal sits at w ~ 0, where canonical quaternions flip sign
    q = np.array([[1.0, 0.0, 0.0, 0.001], [-1.0, 0.01, 0.0, 0.001]])
    actions = np.concatenate([np.zeros((2, 3)), q, np.zeros((2, 1))], axis=1)
    encoded = ActionCodec.fitted(RotationRepr.QUAT, actions).encode(actions)
    assert encoded[0, 3] > 0 and encoded[1, 3] > 0


def test_decode_normalises_and_clips() -> None:
    codec = ActionCodec(RotationRepr.QUAT)
    decoded = codec.decode(np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 2.0, 1.7]))
    assert np.allclose(decoded[3:7], [0, 0, 0, 1]) and decoded[7] == 1.0
    assert np.allclose(codec.decode(np.array([0, 0, 0, 0, 0, 0, 0, 0.0]))[3:7], [0, 0, 0, 1])


def _observation(objects: dict[str, Pose]) -> Observation:
    eef = Pose.from_pos_quat([0.1, 0.0, 0.2, 1.0, 0.0, 0.0, 0.0])
    return Observation(step=0, eef_pose=eef, gripper_width=0.04, object_poses=objects)


def test_layout_follows_the_task_order() -> None:
    layout = ObsLayout.for_task("stack")
    assert layout.object_names == ("blue_block", "green_block", "goal_region")
    assert layout.state_dim == 10 + 3 * 9 == 37
    assert ObsLayout.for_task("pick-place").state_dim == 28
    poses = {n: Pose.from_position([i, 2 * i, 3 * i]) for i, n in enumerate(layout.object_names)}
    shuffled = dict(reversed(list(poses.items())))
    state = layout.observation_state(_observation(shuffled))
    assert state.shape == (37,)
    assert np.allclose(state[:3], [0.1, 0.0, 0.2]) and state[9] == 0.04
    assert np.allclose(state[10 + 9 : 10 + 12], [1, 2, 3])  # green_block second, whatever the dict
    assert ObsLayout.from_dict(layout.to_dict()) == layout
    with pytest.raises(UnknownTaskError):
        ObsLayout.for_task("stak")


def test_layout_names_missing_objects() -> None:
    layout = ObsLayout.for_task("stack")
    with pytest.raises(PolicyError, match=r"lacks objects \['goal_region'\]"):
        layout.observation_state(
            _observation({"blue_block": Pose.identity(), "green_block": Pose.identity()})
        )


def test_delta_actions() -> None:
    eef = Pose.from_pos_quat([0.1, 0.2, 0.3, 0, 0, 0, 1])
    turn = Rotation.from_rotvec([0.0, 0.0, 0.2]).as_quat()
    goal = np.array([0.15, 0.2, 0.25, *turn, 1.0])
    delta = delta_action(goal, eef)
    assert np.allclose(delta, [0.05, 0.0, -0.05, 0.0, 0.0, 0.2, 1.0])
    assert delta_actions(np.stack([goal, goal]), eef.as_pos_quat()).shape == (2, 7)
    same = np.concatenate([eef.as_pos_quat(), [-1.0]])
    assert np.allclose(delta_action(same, eef), [0, 0, 0, 0, 0, 0, -1])


def test_normalizer_round_trip_and_floor() -> None:
    rng = np.random.default_rng(3)
    rows = [rng.normal(5.0, 2.0, (30, 4)), rng.normal(5.0, 2.0, (20, 4))]
    rows[0][:, 3] = rows[1][:, 3] = 1.5  # a constant dimension
    norm = Normalizer.fit(rows)
    data = np.concatenate(rows)
    z = norm.normalize(data)
    assert np.allclose(z[:, :3].mean(axis=0), 0.0, atol=1e-12)
    assert np.allclose(z[:, :3].std(axis=0), 1.0)
    assert np.allclose(z[:, 3], 0.0) and norm.std[3] == pytest.approx(1e-2)
    assert np.allclose(norm.denormalize(z), data)
    again = Normalizer.from_dict(norm.to_dict())
    assert np.array_equal(again.mean, norm.mean) and np.array_equal(again.std, norm.std)
    with pytest.raises(ValueError, match="std must be positive"):
        Normalizer(np.zeros(2), np.array([1.0, 0.0]))


def test_delta_scale_keeps_zero_and_direction() -> None:
    deltas = [np.tile([0.01, 0.02, 0.0, 0.0, 0.0, 0.0, 1.0], (10, 1))]
    scale = DeltaScale.fit(deltas)
    assert np.allclose(scale.scale, [0.01, 0.02, 1e-3, 0.05, 0.05, 0.05, 1.0])
    assert np.array_equal(scale.apply(np.zeros(7)), np.zeros(7))
    assert np.allclose(scale.apply(deltas[0][0]), [1, 1, 0, 0, 0, 0, 1])
    assert np.array_equal(DeltaScale.from_dict(scale.to_dict()).scale, scale.scale)


def test_act_config_validation_names_field_and_value() -> None:
    assert ACTConfig().chunk_size == 20
    with pytest.raises(ValueError, match=r"ACTConfig.chunk_size must be a positive integer, got 0"):
        ACTConfig(chunk_size=0)
    with pytest.raises(ValueError, match=r"ACTConfig.d_model \(100\) must be divisible by"):
        ACTConfig(d_model=100, n_heads=8)
    with pytest.raises(ValueError, match=r"ACTConfig.dropout must be in \[0, 1\), got 1.5"):
        ACTConfig(dropout=1.5)
    with pytest.raises(ValueError, match=r"ACTConfig.kl_weight must be finite and >= 0, got -1"):
        ACTConfig(kl_weight=-1.0)
    with pytest.raises(ValueError, match=r"ACTConfig.rotation must be one of rot6d, quat"):
        ACTConfig(rotation="euler")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"ACTConfig.object_offsets needs object_poses"):
        ACTConfig(object_poses=False, object_offsets=True)
    config = ACTConfig(rotation="quat", chunk_size=5)  # type: ignore[arg-type]
    assert config.rotation is RotationRepr.QUAT
    assert ACTConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match=r"unknown ACTConfig fields \['layers'\]"):
        ACTConfig.from_dict({"layers": 3})
