"""The vision policy: camera images and the robot's own state, never an object's pose."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from clitools import assert_one_error_line, run_cli  # noqa: E402
from demoforge.core import Pose  # noqa: E402
from demoforge.data.hdf5_layout import iter_demos  # noqa: E402
from demoforge.envs import make_env  # noqa: E402
from demoforge.envs import registry as envs_registry  # noqa: E402
from demoforge.envs.registry import register_task, task_spec  # noqa: E402
from demoforge.plugins import load_object  # noqa: E402
from demoforge.policy.act.config import ACTConfig  # noqa: E402
from demoforge.policy.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from demoforge.policy.dataset import POSITION_TARGET_SCALE, Batch, position_targets  # noqa: E402
from demoforge.policy.errors import CheckpointError, PolicyError  # noqa: E402
from demoforge.policy.evaluate import AgentKind, EvaluateConfig, evaluate  # noqa: E402
from demoforge.policy.features import ObsLayout  # noqa: E402
from demoforge.policy.image_encoder import (  # noqa: E402
    KeypointImageFeatures,
    prepare_images,
    random_shift,
    spatial_soft_argmax,
)
from demoforge.policy.mlp.config import MLPConfig  # noqa: E402
from demoforge.policy.mlp.model import ChunkMLP  # noqa: E402
from demoforge.policy.pretrain import draw_scenes, scene_seeds  # noqa: E402
from demoforge.policy.trained import TrainedPolicy  # noqa: E402
from demoforge.policy.training import TrainConfig, train_policy  # noqa: E402
from demoforge.policy.vision.config import VisionConfig  # noqa: E402

from .conftest import IMAGE_SIZE, train_steps  # noqa: E402

TINY = VisionConfig(
    chunk_size=5, hidden=32, n_blocks=1, image_size=IMAGE_SIZE, image_channels=8
)  # fmt: skip
SEES = (
    f"camera 'overview' images ({IMAGE_SIZE}x{IMAGE_SIZE} px) and the robot's own state "
    "(end-effector pose, gripper width); no object poses"
)


@pytest.fixture(scope="module")
def vision_policy(stack_images: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("vision") / "policy"
    result = train_policy(
        TrainConfig(data=stack_images, out=out, epochs=1, policy=TINY, pretrain_scenes=0)
    )
    assert result.sees == SEES
    return out


def _moved(poses: Any, offset: float) -> dict[str, Pose]:
    return {
        name: Pose.from_pos_quat(np.r_[pose.position + offset, [0.0, 0.0, 0.0, 1.0]])
        for name, pose in poses.items()
    }


def test_no_object_pose_reaches_the_policy(vision_policy: Path) -> None:
    policy = load_checkpoint(vision_policy, "stack")
    assert policy.layout.object_names == () and policy.layout.state_dim == 10
    assert policy.layout.sees() == SEES
    assert torch.load(vision_policy / "policy.pt", weights_only=True)["sees"] == SEES
    env = make_env("stack", render_every_step=True, image_size=(IMAGE_SIZE, IMAGE_SIZE))
    try:
        obs = env.reset(7)
    finally:
        env.close()
    chunk = policy.predict(obs)
    for poses in (_moved(obs.object_poses, 0.05), _moved(obs.object_poses, -0.3), {}):
        other = dataclasses.replace(obs, object_poses=poses)
        assert np.array_equal(
            policy.layout.observation_state(other), policy.layout.observation_state(obs)
        )
        assert np.array_equal(policy.predict(other), chunk)
    # and what it is trained on does not hold them either
    demo = next(iter_demos(policy.training["data"]))
    still = dataclasses.replace(
        demo, object_poses={n: np.zeros_like(p) for n, p in demo.object_poses.items()}
    )
    assert np.array_equal(policy.layout.demo_states(still), policy.layout.demo_states(demo))
    with pytest.raises(ValueError, match="object_poses must be False"):
        VisionConfig(object_poses=True)


def test_state_policy_says_it_sees_ground_truth_poses() -> None:
    layout = ObsLayout.for_task("stack")
    assert layout.sees() == (
        "the robot's own state (end-effector pose, gripper width) and the ground-truth pose "
        "of every object (blue_block, green_block, goal_region) at every step; no camera"
    )
    assert (
        "images (128x128 px), the robot's own state"
        in dataclasses.replace(layout, camera="overview", image_shape=(128, 128)).sees()
    )


def test_random_shift_moves_each_image_by_its_own_whole_pixels() -> None:
    generator = torch.Generator().manual_seed(0)
    images = torch.arange(8 * 8, dtype=torch.uint8).reshape(1, 1, 8, 8).repeat(16, 3, 1, 1)
    assert random_shift(images, 0, generator) is images
    shifted = random_shift(images, 2, generator)
    assert shifted.shape == images.shape and shifted.dtype == torch.uint8
    padded = torch.nn.functional.pad(images[:1].float(), (2, 2, 2, 2), mode="replicate")[0, 0]
    crops = {
        (r, c): padded[r : r + 8, c : c + 8].to(torch.uint8) for r in range(5) for c in range(5)
    }
    found = [next(k for k, crop in crops.items() if torch.equal(crop, s[0])) for s in shifted]
    assert len(set(found)) > 3  # shifts differ from image to image
    assert all(torch.equal(s[0], s[1]) for s in shifted)  # one shift for all channels


def test_dataset_without_images_is_one_line(stack_run: Path, tmp_path: Path) -> None:
    result = run_cli(
        "train", "--policy", "vision", "--data", stack_run / "demos.hdf5", "--out",
        tmp_path / "policy", "--epochs", "1",
    )  # fmt: skip
    assert_one_error_line(result, "reads camera 'overview' images, which")
    assert "generate ... --images" in result.stderr and "demoforge render" in result.stderr
    assert "--size 84" in result.stderr
    assert not (tmp_path / "policy").exists()


def _with_camera(policy: TrainedPolicy, camera: str) -> TrainedPolicy:
    layout = dataclasses.replace(policy.layout, camera=camera)
    config = dataclasses.replace(policy.config, camera=camera)
    stats = dataclasses.replace(policy.stats, layout=layout)
    return TrainedPolicy(policy.model, config, stats, policy.task, policy.training)


def test_a_camera_the_task_lacks_is_one_line(vision_policy: Path, tmp_path: Path) -> None:
    side = save_checkpoint(
        tmp_path / "side.pt", _with_camera(load_checkpoint(vision_policy), "side")
    )
    result = run_cli(
        "evaluate", "--task", "stack", "--agent", "il", "--policy", side, "--episodes", "1"
    )
    assert_one_error_line(result, f"reads camera 'side' images ({IMAGE_SIZE}x{IMAGE_SIZE} px)")
    assert "task 'stack' has no such camera (it has overview, workspace)" in result.stderr


def wide_camera_stack(**kwargs: Any) -> Any:
    """The stack task with an overview camera that always draws 48 x 48 px."""
    kwargs.pop("image_size", None)
    return load_object(task_spec("stack").entry_point, "stack")(image_size=(48, 48), **kwargs)


def test_a_camera_of_another_resolution_is_one_line(
    vision_policy: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(envs_registry, "TASKS", dict(envs_registry.TASKS))  # gone after it
    spec = dataclasses.replace(
        task_spec("stack"), name="stack-48px", entry_point=f"{__name__}:wide_camera_stack"
    )
    register_task(spec)
    config = EvaluateConfig(task="stack-48px", agent=AgentKind.IL, episodes=1, policy=vision_policy)
    with pytest.raises(PolicyError) as raised:
        evaluate(config)
    message = str(raised.value)
    assert "\n" not in message
    assert f"image is 48x48 px; the policy was trained on {IMAGE_SIZE}x{IMAGE_SIZE} px" in message


def test_ensemble_with_the_vision_policy_runs_an_episode(
    vision_policy: Path, stack_run: Path
) -> None:
    result = run_cli(
        "evaluate", "--task", "stack", "--agent", "ensemble", "--policy", vision_policy,
        "--annotations", stack_run, "--episodes", "1", "--max-steps", "40",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "ensemble on stack: success" in result.stdout
    assert (
        "ensemble sees the plan: every object's ground-truth pose in the scene's first "
        f"observation; the policy: {SEES}"
    ) in " ".join(result.stdout.split())
    report = evaluate(
        EvaluateConfig(
            task="stack", agent=AgentKind.ENSEMBLE, episodes=1, max_steps=40,
            policy=vision_policy, annotations=stack_run,
        )
    )  # fmt: skip
    (episode,) = report.episodes
    assert episode.steps >= 1 and "switches" in episode.log
    assert report.sees.endswith(SEES)
    alone = run_cli(
        "evaluate", "--task", "stack", "--agent", "il", "--policy", vision_policy,
        "--episodes", "1", "--max-steps", "5",
    )  # fmt: skip
    assert alone.returncode == 0, alone.stderr
    assert f"il sees {SEES}" in " ".join(alone.stdout.split())


def test_train_help_says_what_each_policy_sees() -> None:
    import typer

    from demoforge.cli import app

    train = typer.main.get_command(app).commands["train"]  # type: ignore[attr-defined]
    (text,) = [p.help for p in train.params if p.name == "policy_name"]
    assert "mlp (chunked residual MLP, the default) and act" in text
    assert "see the robot's own state and the ground-truth pose of every object" in text
    assert "vision (the chunked MLP) sees the camera's images and the robot's own state" in text
    assert "no object poses" in text


def test_a_task_of_other_objects_is_refused(vision_policy: Path) -> None:
    policy = load_checkpoint(vision_policy, "stack-walking")  # the same objects: runs
    with pytest.raises(CheckpointError, match="on task 'stack', whose scenes hold blue_block"):
        policy.check_task("pick-place")


def test_spatial_soft_argmax_finds_each_maps_peak() -> None:
    logits = torch.zeros(1, 2, 5, 7)
    logits[0, 0, 4, 0] = 50.0  # bottom-left cell
    logits[0, 1, 2, 3] = 50.0  # the centre
    points = spatial_soft_argmax(logits, torch.tensor(1.0))
    np.testing.assert_allclose(points[0].numpy(), [-1.0, 0.0, 1.0, 0.0], atol=1e-6)
    flat = spatial_soft_argmax(torch.zeros(1, 1, 4, 4), torch.tensor(1.0))
    np.testing.assert_allclose(flat[0].numpy(), [0.0, 0.0], atol=1e-6)  # no peak: the middle


def test_keypoint_features_follow_a_moving_spot() -> None:
    """A keypoint of a bright spot moves with it: the feature keeps where things are."""
    torch.manual_seed(0)
    encoder = KeypointImageFeatures(image_size=32, channels=8, width=16, keypoints=4)
    images = torch.zeros(2, 3, 32, 32, dtype=torch.uint8)
    images[0, :, 4:8, 4:8] = 255
    images[1, :, 4:8, 20:24] = 255
    x = images.float() / 255.0
    points = spatial_soft_argmax(encoder.convs((x - 0.5) / 0.25), torch.tensor(0.05))
    assert not torch.allclose(points[0], points[1], atol=1e-3)


class _FixedMaps(torch.nn.Module):
    """Stands in for the convolutions: the same keypoint maps whatever the image."""

    def __init__(self, maps: torch.Tensor) -> None:
        super().__init__()
        self.maps = maps

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.maps.expand(images.shape[0], -1, -1, -1)


def test_keypoint_presence_adds_each_maps_largest_logit() -> None:
    """Beside each map's expected (x, y), how strongly its channel finds what it looks for."""
    maps = torch.zeros(1, 2, 5, 5)
    maps[0, 0, 2, 2] = 3.0  # a faint thing at the centre
    maps[0, 1, 2, 2] = 9.0  # a strong one at the same place
    encoder = KeypointImageFeatures(image_size=8, channels=8, width=6, keypoints=2, presence=True)
    encoder.convs = _FixedMaps(maps)
    encoder.project, encoder.norm = torch.nn.Identity(), torch.nn.Identity()
    features = encoder(torch.zeros(1, 3, 8, 8, dtype=torch.uint8))[0]
    np.testing.assert_allclose(features[:4].detach().numpy(), 0.0, atol=1e-6)  # both centred
    np.testing.assert_allclose(features[4:].detach().numpy(), [3.0, 9.0])  # told apart
    plain = KeypointImageFeatures(image_size=8, channels=8, width=6, keypoints=2)
    assert plain.project.in_features == 4 and encoder.presence and not plain.presence


def test_an_older_checkpoints_config_keeps_the_network_it_was_trained_with() -> None:
    """A config saved before keypoint presence and the hidden head existed loads without them."""
    older = {k: v for k, v in VisionConfig().to_dict().items()
             if k not in ("keypoint_presence", "position_head")}  # fmt: skip
    config = VisionConfig.from_dict(older)
    assert config.keypoint_presence is False and config.position_head == "linear"
    assert VisionConfig.from_dict(VisionConfig().to_dict()) == VisionConfig()  # today's: as saved


def test_presence_and_the_position_head_are_checked() -> None:
    with pytest.raises(ValueError, match="keypoint_presence needs image_features='keypoints'"):
        MLPConfig(use_images=True, keypoint_presence=True)
    with pytest.raises(ValueError, match="position_head must be linear or mlp"):
        VisionConfig(position_head="deep")  # type: ignore[arg-type]
    generator = torch.Generator().manual_seed(0)
    config = VisionConfig(chunk_size=2, hidden=32, n_blocks=1, image_size=16, image_channels=8,
                          position_head="mlp")  # fmt: skip
    head = ChunkMLP(config, 10, 10, generator, object_dim=6).position_head
    assert head is not None and [type(m).__name__ for m in head] == [
        "LayerNorm", "Linear", "GELU", "Linear",
    ]  # fmt: skip


def test_the_position_loss_trains_a_head_no_checkpoint_keeps(
    stack_images: Path, tmp_path: Path
) -> None:
    config = dataclasses.replace(TINY, object_position_loss=1.0)
    result = train_policy(
        TrainConfig(data=stack_images, out=tmp_path, epochs=1, policy=config, pretrain_scenes=0)
    )
    assert result.curve[-1].loss > result.curve[-1].l1  # the auxiliary term is in the loss
    payload = torch.load(result.checkpoint, weights_only=True)
    assert payload["state_dict"] and not any(
        k.startswith("position_head") for k in payload["state_dict"]
    )
    policy = load_checkpoint(tmp_path, "stack")  # the network that runs has no head
    assert policy.model.position_head is None and policy.layout.object_names == ()
    assert policy.config.object_position_loss == 1.0


def test_position_targets_are_every_objects_position_from_the_workspace_centre(
    stack_images: Path,
) -> None:
    demos = list(iter_demos(stack_images))[:2]
    targets = position_targets(demos, "stack")
    spec = task_spec("stack")
    raw = np.concatenate(
        [np.concatenate([d.object_poses[n][:, :3] for n in spec.object_names], axis=1)
         for d in demos]
    )  # fmt: skip
    assert targets.shape == (sum(len(d) for d in demos), 3 * len(spec.object_names))
    centre = (np.asarray(spec.workspace.low) + np.asarray(spec.workspace.high)) / 2
    np.testing.assert_allclose(targets * POSITION_TARGET_SCALE + np.tile(centre, 3), raw)


def test_position_targets_follow_the_blocks_roles_in_a_flipped_scene(
    stack_images: Path,
) -> None:
    """On stack-flipped the bottom block's position comes first, whatever its colour."""
    demo = next(iter(iter_demos(stack_images)))
    scene = dataclasses.replace(demo.scene, params={**demo.scene.params, "flipped": True})
    flipped = dataclasses.replace(demo, scene=scene)
    as_is = position_targets([demo], "stack-flipped")
    swapped = position_targets([flipped], "stack-flipped")
    np.testing.assert_allclose(swapped[:, :3], as_is[:, 3:6])  # green first: the bottom block
    np.testing.assert_allclose(swapped[:, 3:6], as_is[:, :3])
    np.testing.assert_allclose(swapped[:, 6:], as_is[:, 6:])  # the goal keeps its place
    assert task_spec("stack-flipped").objects_by_role({"flipped": True})[:2] == (
        "green_block", "blue_block",
    )  # fmt: skip
    assert task_spec("pick-place").objects_by_role({"flipped": True}) == (
        "green_block", "goal_region",
    )  # fmt: skip


def test_the_position_head_learns_where_a_spot_is() -> None:
    """From the image features alone, the head finds a spot's place: what the loss teaches."""
    generator = torch.Generator().manual_seed(0)
    config = VisionConfig(chunk_size=2, hidden=32, n_blocks=1, image_size=16, image_channels=8,
                          object_position_loss=1.0)  # fmt: skip
    model = ChunkMLP(config, 10, 10, generator, object_dim=2)
    corners = torch.randint(0, 12, (256, 2), generator=generator)
    images = torch.zeros(256, 3, 16, 16, dtype=torch.uint8)
    for image, (row, col) in zip(images, corners.tolist(), strict=True):
        image[:, row : row + 4, col : col + 4] = 255
    no_pad = torch.zeros(256, 2, dtype=torch.bool)
    targets = (corners.float() - 5.5) / 3.5
    batch = Batch(torch.zeros(256, 10), torch.zeros(256, 2, 10), no_pad, images, targets)
    losses = [float(t.total - t.l1) for t in train_steps(model, batch, generator, 150, 3e-3)]
    assert losses[-1] < 0.25 * losses[0]


def test_the_position_loss_needs_images_and_a_head() -> None:
    with pytest.raises(ValueError, match="object_position_loss trains the image features"):
        MLPConfig(object_position_loss=1.0)
    with pytest.raises(ValueError, match="ACT has no position head"):
        ACTConfig(use_images=True, object_position_loss=1.0)
    with pytest.raises(ValueError, match="finite and >= 0"):
        VisionConfig(object_position_loss=-1.0)
    with pytest.raises(ValueError, match="which --policy act has not"):
        TrainConfig(data=Path("d.hdf5"), out=Path("o"), policy=ACTConfig(use_images=True),
                    pretrain_scenes=10)  # fmt: skip


def test_a_policy_of_the_workspace_camera_is_evaluated_with_it(
    stack_images: Path, tmp_path: Path
) -> None:
    """The env draws the camera the policy reads, whichever of the task's it is."""
    from demoforge.data.render import render_dataset

    data = tmp_path / "workspace.hdf5"
    render_dataset(stack_images, data, "workspace", size=(IMAGE_SIZE, IMAGE_SIZE))
    config = dataclasses.replace(TINY, camera="workspace")
    out = tmp_path / "policy"
    result = train_policy(
        TrainConfig(data=data, out=out, epochs=1, policy=config, pretrain_scenes=0)
    )
    assert result.sees.startswith(f"camera 'workspace' images ({IMAGE_SIZE}x{IMAGE_SIZE} px)")
    report = evaluate(
        EvaluateConfig(task="stack", agent=AgentKind.IL, episodes=1, policy=out, max_steps=3)
    )
    assert len(report.episodes) == 1 and report.episodes[0].steps == 3


def test_pretraining_teaches_the_encoder_from_drawn_scenes(
    stack_images: Path, tmp_path: Path
) -> None:
    """Scenes the env samples, not demos; their images are the policy camera's."""
    scenes = draw_scenes("stack", "overview", (IMAGE_SIZE, IMAGE_SIZE), IMAGE_SIZE, 3, seed=0)
    assert scenes.images.shape == (3, 3, IMAGE_SIZE, IMAGE_SIZE)
    assert scenes.positions.shape == (3, 9) and len(set(scene_seeds(0, 50))) == 50
    env = make_env("stack", image_size=(IMAGE_SIZE, IMAGE_SIZE))
    try:
        first = env.reset(scene_seeds(0, 1)[0])
    finally:
        env.close()
    np.testing.assert_array_equal(
        scenes.images[0].numpy(), prepare_images(first.images["overview"][None], IMAGE_SIZE)[0]
    )
    no_loss = dataclasses.replace(TINY, object_position_loss=0.0)
    config = TrainConfig(data=stack_images, out=tmp_path, epochs=1, policy=no_loss,
                         pretrain_scenes=4, pretrain_steps=2)  # fmt: skip
    result = train_policy(config)
    training = load_checkpoint(tmp_path).training
    assert training["pretrain_scenes"] == 4 and training["pretrain_final_loss"] > 0
    assert result.curve[-1].loss == result.curve[-1].l1  # no position loss on the demos
    with pytest.raises(ValueError, match="the policy reads none"):
        TrainConfig(data=stack_images, out=tmp_path, pretrain_scenes=4)


def test_scenes_drawn_by_two_workers_are_the_ones_one_draws() -> None:
    """Each scene comes from its own seed: splitting the seeds between processes changes
    nothing, in order too (the scenes are distinct, so a reordering would show)."""
    one = draw_scenes("stack", "overview", (IMAGE_SIZE, IMAGE_SIZE), IMAGE_SIZE, 3, seed=1)
    two = draw_scenes("stack", "overview", (IMAGE_SIZE, IMAGE_SIZE), IMAGE_SIZE, 3, seed=1,
                      workers=2)  # fmt: skip
    assert not torch.equal(one.positions[0], one.positions[1])
    assert torch.equal(one.images, two.images) and torch.equal(one.positions, two.positions)
    with pytest.raises(ValueError, match="workers must be at least 1"):
        draw_scenes("stack", "overview", (IMAGE_SIZE, IMAGE_SIZE), IMAGE_SIZE, 3, 1, workers=0)


def test_a_policy_reading_its_position_estimate_keeps_the_head(
    stack_images: Path, tmp_path: Path
) -> None:
    config = dataclasses.replace(TINY, object_position_loss=1.0, position_inputs=True)
    result = train_policy(
        TrainConfig(data=stack_images, out=tmp_path, epochs=1, policy=config, pretrain_scenes=0)
    )
    state = torch.load(result.checkpoint, weights_only=True)["state_dict"]
    assert any(k.startswith("position_head") for k in state)
    policy = load_checkpoint(tmp_path, "stack")
    assert policy.model.position_in is not None and policy.layout.object_names == ()
    env = make_env("stack", render_every_step=True, image_size=(IMAGE_SIZE, IMAGE_SIZE))
    try:
        obs = env.reset(7)
    finally:
        env.close()
    moved = dataclasses.replace(obs, object_poses=_moved(obs.object_poses, 0.05))
    assert np.array_equal(policy.predict(moved), policy.predict(obs))  # pixels, not poses
    with pytest.raises(ValueError, match="a position head nothing trains"):
        untrained = dataclasses.replace(TINY, position_inputs=True, object_position_loss=0.0)
        TrainConfig(data=stack_images, out=tmp_path, policy=untrained, pretrain_scenes=0)
