"""Policy families, the relative action frame and idle steps: one contract for every family."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from demoforge.policy.act.config import ACTConfig  # noqa: E402
from demoforge.policy.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from demoforge.policy.config import ActionFrame, PolicyConfig  # noqa: E402
from demoforge.policy.dataset import (  # noqa: E402
    active_steps,
    build_chunk_data,
    fit_statistics,
    observation_layout,
    without_idle_steps,
)
from demoforge.policy.errors import CheckpointError, PolicyError  # noqa: E402
from demoforge.policy.families import (  # noqa: E402
    DEFAULT_FAMILY,
    FAMILIES,
    build_network,
    policy_family,
)
from demoforge.policy.features import ObsLayout  # noqa: E402
from demoforge.policy.mlp.config import MLPConfig  # noqa: E402
from demoforge.policy.trained import TrainedPolicy  # noqa: E402
from demoforge.policy.vision.config import VisionConfig  # noqa: E402

from .conftest import synthetic_demo, train_steps  # noqa: E402

TINY: dict[str, PolicyConfig] = {
    "act": ACTConfig(
        chunk_size=4, d_model=16, n_heads=2, dim_feedforward=32, n_encoder_layers=1,
        n_decoder_layers=1, n_vae_layers=1, latent_dim=4, action_frame=ActionFrame.RELATIVE,
        object_offsets=True,
    ),
    "mlp": MLPConfig(chunk_size=4, hidden=32, n_blocks=1),
    "vision": VisionConfig(chunk_size=4, hidden=32, n_blocks=1, image_size=16, image_channels=8),
}  # fmt: skip
VARIANTS: dict[str, PolicyConfig] = {
    "vision-keypoints": replace(TINY["vision"], image_features="keypoints", keypoints=4),
}
"""Configs of other networks within a family: trained and round-tripped as the families are."""


def test_every_registered_family_has_a_tiny_config_here() -> None:
    assert set(TINY) == set(FAMILIES) and DEFAULT_FAMILY in FAMILIES
    for name, family in FAMILIES.items():
        assert family.name == name and family.config.family == name
        assert isinstance(TINY[name], family.config)


def _policy(config: PolicyConfig, seed: int = 0) -> TrainedPolicy:
    demos = [synthetic_demo(i) for i in range(3)]
    layout = ObsLayout.for_task("stack", None, config.object_offsets)
    stats = fit_statistics(demos, layout, config)
    model = build_network(
        config, layout.state_dim, stats.codec.dim, torch.Generator().manual_seed(seed)
    )
    return TrainedPolicy(model.eval(), config, stats, "stack")


@pytest.mark.parametrize("name", sorted(FAMILIES) + sorted(VARIANTS))
def test_family_trains_down_and_round_trips_through_a_checkpoint(name: str, tmp_path: Path) -> None:
    config = (TINY | VARIANTS)[name]
    size = config.image_size if config.use_images else None
    demos = [synthetic_demo(i, steps=12, image_size=size) for i in range(3)]
    layout = observation_layout("stack", config, demos)
    stats = fit_statistics(demos, layout, config)
    data = build_chunk_data(demos, stats, config)
    g = torch.Generator().manual_seed(0)
    model = build_network(config, layout.state_dim, stats.codec.dim, g)
    batch = data.batch(torch.arange(len(data)))
    losses = [float(t.l1) for t in train_steps(model, batch, g, 60, 3e-3)]
    assert losses[-1] < 0.5 * losses[0]
    policy = TrainedPolicy(model.eval(), config, stats, "stack")
    save_checkpoint(tmp_path / "policy.pt", policy)
    loaded = load_checkpoint(tmp_path, "stack")
    assert type(loaded.model) is type(model) and loaded.config == config
    obs = demos[0].observation(5)
    assert np.array_equal(loaded.predict(obs), policy.predict(obs))


def test_relative_targets_come_back_as_absolute_goals() -> None:
    """``predict`` adds the EE position back, so chunks of different steps can be ensembled."""
    policy = _policy(MLPConfig(chunk_size=4, hidden=32, n_blocks=1))
    for step in (0, 3, 7):
        obs = synthetic_demo(0).observation(step)
        state = policy.stats.state_norm.normalize(policy.layout.observation_state(obs))
        with torch.no_grad():
            output = policy.model.predict(torch.from_numpy(state).float()[None])[0].numpy()
        relative = policy.stats.target_norm.denormalize(output)[:, :3]
        goals = policy.decode(policy.predict(obs))[:, :3]
        assert np.allclose(goals, relative + obs.eef_pose.position, atol=1e-6)


def test_relative_frame_targets_are_goal_minus_the_query_steps_eef() -> None:
    config = MLPConfig(chunk_size=3, hidden=8, n_blocks=1)
    demo = synthetic_demo(0, steps=5)
    stats = fit_statistics([demo], ObsLayout.for_task("stack", None, True), config)
    data = build_chunk_data([demo], stats, config)
    raw = stats.target_norm.denormalize(data.chunks.double().numpy())
    for t in range(5):
        for k in range(3):
            step = min(t + k, 4)
            expected = demo.actions[step, :3] - demo.eef_poses[t, :3]
            assert np.allclose(raw[t, k, :3], expected, atol=1e-6)


def test_object_offsets_are_object_minus_eef_positions() -> None:
    demo = synthetic_demo(0, steps=4)
    plain = ObsLayout.for_task("stack").demo_states(demo)
    with_offsets = ObsLayout.for_task("stack", None, True).demo_states(demo)
    assert with_offsets.shape == (4, plain.shape[1] + 9)
    assert np.array_equal(with_offsets[:, : plain.shape[1]], plain)
    blue = demo.object_poses["blue_block"][:, :3] - demo.eef_poses[:, :3]
    assert np.allclose(with_offsets[:, plain.shape[1] : plain.shape[1] + 3], blue)
    obs_state = ObsLayout.for_task("stack", None, True).observation_state(demo.observation(2))
    assert np.allclose(obs_state, with_offsets[2])
    offsets_only = ObsLayout.for_task("stack", None, True, object_world_positions=False)
    assert offsets_only.state_dim == with_offsets.shape[1] - 9
    states = offsets_only.demo_states(demo)
    assert np.array_equal(states[:, :10], plain[:, :10])  # eef, gripper
    assert np.array_equal(states[:, 10:16], plain[:, 13:19])  # blue's orientation, no position
    assert np.allclose(states[:, -9:-6], blue)
    assert "no object world positions, object offsets" in offsets_only.describe()


def test_idle_steps_are_waits_in_one_unchanging_state() -> None:
    demo = synthetic_demo(0, steps=12)
    eef = np.array(demo.eef_poses)
    eef[4:9] = eef[4]  # the arm waits at step 4 for 5 steps ...
    actions = np.array(demo.actions)
    actions[4:9, :3] = eef[4, :3]
    actions[:, 7] = -1.0
    actions[7:, 7] = 1.0  # ... and closes the gripper at step 7
    widths = np.full(12, 0.08)  # the fingers do not move
    waiting = replace(demo, eef_poses=eef, actions=actions, gripper_widths=widths)
    kept = active_steps(waiting).tolist()
    assert kept == [0, 1, 2, 3, 7, 8, 9, 10, 11]  # 4-6: waits; 7: a new command; 8: leaves
    trimmed = without_idle_steps(waiting)
    assert len(trimmed) == 9 and np.array_equal(trimmed.actions, actions[kept])
    moving = synthetic_demo(1, steps=12)
    assert without_idle_steps(moving) is moving


def test_unknown_family_and_foreign_checkpoints_are_one_line_errors(tmp_path: Path) -> None:
    with pytest.raises(
        PolicyError, match=r"unknown policy 'mpl'; did you mean 'mlp'\? \(policies: "
    ):
        policy_family("mpl")
    save_checkpoint(tmp_path / "p.pt", _policy(TINY["mlp"]))
    payload = torch.load(tmp_path / "p.pt", weights_only=True)
    payload["family"] = "act"  # mlp weights and config under another family's name
    torch.save(payload, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match=r"foreign.pt is damaged: ") as caught:
        load_checkpoint(tmp_path / "foreign.pt")
    assert "\n" not in str(caught.value)
    payload["family"] = "diffusion"
    torch.save(payload, tmp_path / "unknown.pt")
    with pytest.raises(CheckpointError, match=r"unknown.pt is damaged: unknown policy 'diffusion'"):
        load_checkpoint(tmp_path / "unknown.pt")


@pytest.mark.parametrize("frame", list(ActionFrame))
def test_eef_shift_moves_the_observed_eef_and_keeps_the_goals(frame: ActionFrame) -> None:
    from demoforge.policy.dataset import EEFShift

    config = MLPConfig(chunk_size=3, hidden=8, n_blocks=1, action_frame=frame)
    demos = [synthetic_demo(i, steps=6) for i in range(2)]
    layout = ObsLayout.for_task("stack", None, True)
    stats = fit_statistics(demos, layout, config)
    data = build_chunk_data(demos, stats, config)
    batch = data.batch(torch.arange(len(data)))
    g = torch.Generator().manual_seed(0)
    shifted = EEFShift.for_data(stats, 0.01).apply(batch, g)
    delta = torch.randn((len(batch.states), 3), generator=torch.Generator().manual_seed(0)) * 0.01
    before = stats.state_norm.denormalize(batch.states.double().numpy())
    after = stats.state_norm.denormalize(shifted.states.double().numpy())
    d = delta.double().numpy()
    assert np.allclose(after[:, :3] - before[:, :3], d, atol=1e-5)  # the EE moves by delta
    offsets = layout.offset_columns()
    for axis in range(3):  # every object offset by -delta
        change = after[:, offsets[axis]] - before[:, offsets[axis]]
        assert np.allclose(change, -d[:, axis : axis + 1], atol=1e-5)
    assert np.allclose(after[:, 3:10], before[:, 3:10], atol=1e-5)  # orientation, gripper stay
    goals_before = stats.target_norm.denormalize(batch.chunks.double().numpy())[..., :3]
    goals_after = stats.target_norm.denormalize(shifted.chunks.double().numpy())[..., :3]
    expected = -d[:, None, :] if frame is ActionFrame.RELATIVE else 0.0
    assert np.allclose(goals_after - goals_before, expected, atol=1e-5)  # same world goal
