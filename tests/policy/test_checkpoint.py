"""Checkpoints: a save/load round trip, and one clear error for a bad or foreign file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from demoforge.errors import DemoforgeError  # noqa: E402
from demoforge.policy.act.config import ACTConfig  # noqa: E402
from demoforge.policy.act.model import ACTModel  # noqa: E402
from demoforge.policy.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from demoforge.policy.dataset import build_chunk_data, chunk_indices, fit_statistics  # noqa: E402
from demoforge.policy.errors import CheckpointError, PolicyError  # noqa: E402
from demoforge.policy.features import ObsLayout  # noqa: E402
from demoforge.policy.trained import TrainedPolicy  # noqa: E402

from .conftest import synthetic_demo  # noqa: E402

TINY = ACTConfig(
    chunk_size=4, d_model=16, n_heads=2, dim_feedforward=32, n_encoder_layers=1,
    n_decoder_layers=1, n_vae_layers=1, latent_dim=4,
)  # fmt: skip


def _policy(task: str = "stack") -> TrainedPolicy:
    demos = [synthetic_demo(i, task=task) for i in range(3)]
    stats = fit_statistics(demos, ObsLayout.for_task(task), TINY)
    model = ACTModel(
        TINY, stats.layout.state_dim, stats.codec.dim, torch.Generator().manual_seed(0)
    )
    model.eval()
    rng = {"generator": torch.Generator().manual_seed(5).get_state()}
    return TrainedPolicy(model, TINY, stats, task, {"seed": 5, "rng": rng})


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[TrainedPolicy, Path]:
    policy = _policy()
    folder = tmp_path_factory.mktemp("ckpt")
    save_checkpoint(folder / "policy.pt", policy)
    return policy, folder


def test_chunks_repeat_the_last_action_and_mark_padding() -> None:
    index, pad = chunk_indices([3, 2], 3)
    assert index.tolist() == [[0, 1, 2], [1, 2, 2], [2, 2, 2], [3, 4, 4], [4, 4, 4]]
    assert pad.tolist() == [
        [False, False, False], [False, False, True], [False, True, True],
        [False, False, True], [False, True, True],
    ]  # fmt: skip
    demos = [synthetic_demo(0, steps=6), synthetic_demo(1, steps=5)]
    stats = fit_statistics(demos, ObsLayout.for_task("stack"), TINY)
    data = build_chunk_data(demos, stats, TINY)
    assert len(data) == 11 and data.states.shape == (11, 37)
    batch = data.batch(torch.tensor([5, 10]))
    assert batch.chunks.shape == (2, 4, 10) and batch.pad[1].tolist() == [False, True, True, True]
    assert stats.scene_seeds == (0, 1) and stats.n_frames == 11


def test_round_trip_keeps_predictions_statistics_and_rng(saved: tuple[TrainedPolicy, Path]) -> None:
    policy, folder = saved
    loaded = load_checkpoint(folder, "stack")  # a folder means its policy.pt
    assert loaded.config == policy.config and loaded.task == "stack"
    assert loaded.layout == policy.layout and loaded.stats.codec == policy.stats.codec
    for name in ("state_norm", "action_norm"):
        assert np.array_equal(getattr(loaded.stats, name).mean, getattr(policy.stats, name).mean)
    assert np.array_equal(loaded.stats.delta_scale.scale, policy.stats.delta_scale.scale)
    assert loaded.stats.scene_seeds == policy.stats.scene_seeds
    obs = synthetic_demo(9).observation(3)
    assert np.array_equal(loaded.predict(obs), policy.predict(obs))
    assert loaded.decode(loaded.predict(obs)).shape == (4, 8)
    state = loaded.training["rng"]["generator"]
    assert torch.equal(state, policy.training["rng"]["generator"])
    restored = torch.Generator()
    restored.set_state(state)
    assert torch.equal(
        torch.rand(3, generator=restored), torch.rand(3, generator=torch.Generator().manual_seed(5))
    )


def test_a_stack_policy_runs_stack_walking(saved: tuple[TrainedPolicy, Path]) -> None:
    assert load_checkpoint(saved[1], "stack-walking").task == "stack"


def test_another_tasks_observation_size_is_one_clear_error(
    saved: tuple[TrainedPolicy, Path],
) -> None:
    with pytest.raises(
        CheckpointError,
        match=r"trained on task 'stack' with observations of 37 values \(eef, gripper, "
        r"blue_block, green_block, goal_region\); task 'pick-place' gives 28 values",
    ):
        load_checkpoint(saved[1], "pick-place")


def test_another_tasks_objects_in_observations_of_the_same_size_are_named() -> None:
    """mug-cleanup and coffee both observe 4 objects (46 values): the objects differ."""
    with pytest.raises(CheckpointError) as raised:
        _policy("mug-cleanup").check_task("coffee")
    message = str(raised.value)
    assert message == (
        "this policy was trained on task 'mug-cleanup', whose observations hold mug, cabinet, "
        "drawer, drawer_handle; task 'coffee' holds coffee_pod, coffee_machine, pod_holder, "
        "lid in their place (46 values each, which mean other things)"
    )


def test_corrupt_checkpoints(saved: tuple[TrainedPolicy, Path], tmp_path: Path) -> None:
    data = (saved[1] / "policy.pt").read_bytes()
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(
        CheckpointError, match=r"truncated.pt is not readable \(corrupt or truncated"
    ):
        load_checkpoint(truncated)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"\x00not a checkpoint" * 10)
    with pytest.raises(CheckpointError, match="is not readable"):
        load_checkpoint(garbage)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(CheckpointError, match="is not a demoforge policy checkpoint"):
        load_checkpoint(other)
    with pytest.raises(CheckpointError, match="not found; train one with demoforge train"):
        load_checkpoint(tmp_path / "missing.pt")
    assert issubclass(CheckpointError, DemoforgeError)


def test_damaged_weights(saved: tuple[TrainedPolicy, Path], tmp_path: Path) -> None:
    payload = torch.load(saved[1] / "policy.pt", weights_only=True)
    del payload["state_dict"]["action_head.weight"]
    damaged = tmp_path / "damaged.pt"
    torch.save(payload, damaged)
    with pytest.raises(CheckpointError, match="is damaged"):
        load_checkpoint(damaged)


def test_save_is_atomic(tmp_path: Path) -> None:
    target = tmp_path / "policy.pt"
    target.write_bytes(b"old")

    policy = _policy()
    unpicklable = {"x": lambda: 0}
    broken = TrainedPolicy(policy.model, policy.config, policy.stats, policy.task, unpicklable)
    with pytest.raises((AttributeError, TypeError, ValueError)):  # pickle's, not ours
        save_checkpoint(target, broken)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["policy.pt"]


def test_image_policy_data_and_prediction(tmp_path: Path) -> None:
    from dataclasses import replace

    from demoforge.core import Observation

    config = ACTConfig(**{**TINY.to_dict(), "use_images": True, "image_size": 16})
    rng = np.random.default_rng(0)
    demos = []
    for i in range(2):
        demo = synthetic_demo(i, steps=6)
        frames = rng.integers(0, 256, (6, 32, 32, 3), dtype=np.uint8)
        demos.append(replace(demo, images={"overview": frames}))
    stats = fit_statistics(demos, ObsLayout.for_task("stack", "overview"), config)
    data = build_chunk_data(demos, stats, config)
    assert data.images is not None and data.images.shape == (12, 3, 16, 16)
    assert data.batch(torch.tensor([0, 7])).images.shape == (2, 3, 16, 16)
    with pytest.raises(PolicyError, match=r"which demo 0 lacks \(it has no images\): make"):
        build_chunk_data([synthetic_demo(0)], stats, config)
    mixed = [demos[0], replace(demos[1], images={"overview": frames[:, :16]})]
    with pytest.raises(PolicyError, match=r"come in several sizes \(32x16, 32x32 px\)"):
        build_chunk_data(mixed, stats, config)
    model = ACTModel(config, 37, stats.codec.dim, torch.Generator().manual_seed(0)).eval()
    policy = TrainedPolicy(model, config, stats, "stack")
    obs = demos[0].observation(2)
    assert policy.predict(obs).shape == (4, 10)
    save_checkpoint(tmp_path / "p.pt", policy)
    assert np.array_equal(load_checkpoint(tmp_path / "p.pt").predict(obs), policy.predict(obs))
    blind = Observation(obs.step, obs.eef_pose, obs.gripper_width, obs.object_poses)
    with pytest.raises(PolicyError, match="reads camera 'overview', which this observation lacks"):
        policy.predict(blind)
