"""Generate -> train -> evaluate il / ff / ensemble, through the real env and real files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from demoforge.data.hdf5_layout import iter_demos  # noqa: E402
from demoforge.envs import make_env  # noqa: E402
from demoforge.generate.store import RunFolder, RunStoreError  # noqa: E402
from demoforge.policy.act.config import ACTConfig  # noqa: E402
from demoforge.policy.checkpoint import load_checkpoint  # noqa: E402
from demoforge.policy.errors import PolicyError  # noqa: E402
from demoforge.policy.evaluate import (  # noqa: E402
    AgentKind,
    EvaluateConfig,
    evaluate,
    evaluation_scene_seeds,
)
from demoforge.policy.feedforward import plan_feedforward  # noqa: E402
from demoforge.policy.mlp.config import MLPConfig  # noqa: E402
from demoforge.policy.training import TrainConfig, train_policy  # noqa: E402
from demoforge.policy.vision.config import VisionConfig  # noqa: E402

SMALL = ACTConfig(
    chunk_size=10, d_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=1,
    n_decoder_layers=1, n_vae_layers=1, latent_dim=8,
)  # fmt: skip


@pytest.fixture(scope="module")
def trained(stack_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("trained") / "policy"
    config = TrainConfig(data=stack_run / "demos.hdf5", out=out, epochs=2, policy=SMALL)
    rows = []
    result = train_policy(config, on_epoch=lambda row, total: rows.append((row, total)))
    assert [total for _, total in rows] == [2, 2]
    rows = [row for row, _ in rows]
    assert [r.epoch for r in rows] == [1, 2] and result.curve == tuple(rows)
    assert result.n_demos == 4 and result.samples_per_s > 0 and result.epochs == 2
    return out


def test_training_writes_checkpoint_and_loss_curve(trained: Path) -> None:
    curve = json.loads((trained / "loss.json").read_text())
    assert [row["epoch"] for row in curve] == [1, 2]
    assert curve[1]["loss"] < curve[0]["loss"]
    assert (trained / "loss.csv").read_text().splitlines()[0] == "epoch,loss,l1,kl,seconds"
    assert (trained / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    policy = load_checkpoint(trained, "stack")
    assert policy.task == "stack" and policy.stats.n_demos == 4
    assert policy.training["epochs"] == 2 and "rng" in policy.training


def test_same_seed_same_weights_and_no_silent_overwrite(
    stack_run: Path, trained: Path, tmp_path: Path
) -> None:
    again = tmp_path / "again"
    train_policy(TrainConfig(data=stack_run / "demos.hdf5", out=again, epochs=2, policy=SMALL))
    a, b = load_checkpoint(trained).model, load_checkpoint(again).model
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)
    with pytest.raises(PolicyError, match="already holds a policy; pass --force"):
        train_policy(TrainConfig(data=stack_run / "demos.hdf5", out=again, epochs=1))
    with pytest.raises(PolicyError, match="training asked for 9"):
        train_policy(
            TrainConfig(data=stack_run / "demos.hdf5", out=tmp_path / "x", num_demos=9, epochs=1)
        )


def test_too_few_demos_says_how_to_extend_the_run(stack_run: Path, tmp_path: Path) -> None:
    """The README's quick start makes 20 demos and its train asks for 100: say what to run."""
    data = stack_run / "demos.hdf5"
    with pytest.raises(PolicyError) as raised:
        train_policy(TrainConfig(data=data, out=tmp_path / "x", num_demos=9, epochs=1))
    message = str(raised.value)
    assert "holds 4 successful demos of 'stack'; training asked for 9" in message
    assert "--num-demos 4" in message
    assert f"--out {stack_run} --num-demos 9 --resume" in message


def test_feedforward_plan_reproduces_the_generated_demo(stack_run: Path) -> None:
    best = RunFolder(stack_run).best_annotation()
    demo = next(
        d for d in iter_demos(stack_run / "demos.hdf5")
        if d.source == f"generated:{best.annotation.annotation_id}"
    )  # fmt: skip
    env = make_env("stack")
    try:
        first = env.reset_to(demo.scene)
        plan = plan_feedforward(best.annotation, best.source, first, env.spec.workspace)
    finally:
        env.close()
    # the demo is the plan up to the step its rollout solved the task
    assert len(plan.goals) >= len(demo)
    assert np.allclose(plan.goals[: len(demo)], demo.actions, atol=1e-9)
    assert plan.eef.shape == (len(plan.goals), 7)
    assert np.allclose(plan.eef[0, :3], first.eef_pose.position, atol=1e-6)
    assert demo.scene.seed in best.scene_seeds


@pytest.mark.parametrize("agent", list(AgentKind))
def test_evaluate_each_agent(agent: AgentKind, stack_run: Path, trained: Path) -> None:
    episodes = 2 if agent is AgentKind.FF else 1
    config = EvaluateConfig(
        task="stack",
        agent=agent,
        episodes=episodes,
        seeds=(0, 1) if agent is AgentKind.FF else (0,),
        policy=trained if agent.needs_policy else None,
        annotations=stack_run if agent.needs_annotations else None,
    )
    seen = []
    report = evaluate(config, on_episode=seen.append)
    assert len(report.episodes) == len(seen) == episodes * len(config.seeds)
    assert len(report.success_rates) == len(config.seeds)
    assert 0.0 <= report.mean <= 1.0 and report.std >= 0.0
    assert all(0 < e.steps <= 300 for e in report.episodes)
    used = set(RunFolder(stack_run).best_annotation().scene_seeds)
    used |= set(load_checkpoint(trained).stats.scene_seeds)
    assert not used & {e.scene_seed for e in report.episodes}
    data = report.to_dict()
    assert json.loads(json.dumps(data))["agent"] == agent.value
    if agent is AgentKind.ENSEMBLE:
        log = report.episodes[0].log
        assert {"switches", "il_steps", "plan_error"} <= set(log)
        assert all(s["to"] in ("il", "ff") for s in log["switches"])


def test_evaluation_scene_seeds() -> None:
    seeds = evaluation_scene_seeds(3, 5)
    assert seeds == evaluation_scene_seeds(3, 5) and len(set(seeds)) == 5
    assert not set(seeds) & set(evaluation_scene_seeds(4, 5))
    skipped = evaluation_scene_seeds(3, 5, exclude=seeds[:2])
    assert skipped[:3] == seeds[2:] and not set(skipped) & set(seeds[:2])


def test_evaluate_config_needs_the_right_inputs(trained: Path) -> None:
    with pytest.raises(ValueError, match="--agent ensemble needs --annotations"):
        EvaluateConfig(task="stack", agent="ensemble", episodes=1, policy=trained)
    with pytest.raises(ValueError, match="--agent il needs --policy"):
        EvaluateConfig(task="stack", agent="il", episodes=1)
    with pytest.raises(ValueError, match="distinct non-negative"):
        EvaluateConfig(task="stack", agent="ff", episodes=1, annotations=trained, seeds=(1, 1))


def test_ff_on_a_folder_that_is_no_run(tmp_path: Path) -> None:
    with pytest.raises(RunStoreError, match="is not a generation run folder: it has no stats.json"):
        RunFolder(tmp_path).best_annotation()


def test_epochs_come_from_the_step_budget(stack_run: Path, tmp_path: Path) -> None:
    # 4 demos in batches of 64: a few steps per epoch; 13 steps need whole epochs
    data = stack_run / "demos.hdf5"
    one = train_policy(TrainConfig(data=data, out=tmp_path / "a", epochs=1, batch_size=64))
    per_epoch = one.n_frames // 64 + (one.n_frames % 64 > 0)
    config = TrainConfig(data=data, out=tmp_path / "p", steps=13, batch_size=64, policy=SMALL)
    assert train_policy(config).epochs == -(-13 // per_epoch)
    for policy in (MLPConfig(), VisionConfig()):
        default = TrainConfig(data=data, out=tmp_path, policy=policy)
        assert default.epochs_for(1000) == policy.default_epochs  # long data: the epochs
        assert default.epochs_for(1) == policy.min_steps  # short data: the fewest steps
    assert VisionConfig().default_epochs < MLPConfig().default_epochs
    # the vision policy's encoder is pretrained unless a run says otherwise; the state's has none
    assert TrainConfig(data=data, out=tmp_path, policy=VisionConfig()).scenes_to_pretrain == 10_000
    assert TrainConfig(data=data, out=tmp_path).scenes_to_pretrain == 0
    assert (
        TrainConfig(
            data=data, out=tmp_path, policy=VisionConfig(), pretrain_scenes=0
        ).scenes_to_pretrain
        == 0
    )
    with pytest.raises(ValueError, match="give epochs or steps, not both"):
        TrainConfig(data=data, out=tmp_path, epochs=2, steps=3)
