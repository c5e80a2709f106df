"""`export --format lerobot`: the feature layout (pure), and a dataset lerobot itself loads."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from clitools import readme_block, run_python
from demoforge.core.demo import Demo
from demoforge.data import write_demos
from demoforge.data.export_common import export_dataset
from demoforge.data.export_lerobot import episode_frames, frame_layout
from demoforge.errors import DependencyNotInstalled, ExportError

from .factories import make_demo

OBJECTS = ("cube", "target")


@pytest.fixture(autouse=True)
def private_hf_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """lerobot's loader caches Arrow files in the datasets cache: keep them out of ~/.cache."""
    try:
        import datasets.config
    except ImportError:
        return
    monkeypatch.setattr(datasets.config, "HF_DATASETS_CACHE", tmp_path / "hf-cache")


@pytest.fixture(scope="module")
def demos() -> list[Demo]:
    rng = np.random.default_rng(11)
    return [make_demo(rng, n_steps=n, image_hw=(6, 8)) for n in (5, 9, 7)]


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory, demos: list[Demo]) -> Path:
    path = tmp_path_factory.mktemp("src") / "demos.hdf5"
    write_demos(path, demos, {"task": "stack"}, np.random.default_rng(0))
    return path


def test_frame_layout_names_every_feature() -> None:
    layout = frame_layout(OBJECTS, {"agentview": (6, 8)}, video=False)
    f = layout.features
    assert f["observation.state"]["shape"] == (9,) and len(f["observation.state"]["names"]) == 9
    assert f["action"]["names"] == ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper"]
    env = f["observation.environment_state"]
    assert env["shape"] == (14,) and env["names"][7:9] == ["target.x", "target.y"]
    assert f["observation.images.agentview"] == {
        "dtype": "image",
        "shape": (6, 8, 3),
        "names": ["height", "width", "channels"],
    }
    video = frame_layout((), {"agentview": (6, 8)}, video=True).features
    assert video["observation.images.agentview"]["dtype"] == "video"
    assert "observation.environment_state" not in video


def test_episode_frames_carry_the_demo(demos: list[Demo]) -> None:
    demo = demos[1]
    layout = frame_layout(OBJECTS, {"agentview": (6, 8)}, video=False)
    frames = list(episode_frames(demo, layout, "stack them"))
    assert len(frames) == len(demo)
    for t, frame in enumerate(frames):
        assert set(frame) == set(layout.features) | {"task"}
        assert frame["task"] == "stack them"
        assert frame["action"].dtype == np.float32
        np.testing.assert_allclose(frame["action"], demo.actions[t], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(frame["observation.state"][:7], demo.eef_poses[t], atol=1e-7)
        np.testing.assert_allclose(frame["observation.state"][7:], demo.gripper_widths[t] / 2)
        np.testing.assert_allclose(
            frame["observation.environment_state"][7:], demo.object_poses["target"][t], atol=1e-7
        )
        np.testing.assert_array_equal(
            frame["observation.images.agentview"], demo.images["agentview"][t]
        )


def test_missing_lerobot_names_the_install(
    tmp_path: Path, source: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "lerobot", None)  # import lerobot -> ImportError
    with pytest.raises(DependencyNotInstalled, match="needs lerobot; .*scripts/install-lerobot.sh"):
        export_dataset(source, tmp_path / "out", "lerobot")
    assert list(tmp_path.iterdir()) == []


def test_existing_out_is_refused_before_lerobot_is_needed(tmp_path: Path, source: Path) -> None:
    (tmp_path / "out").mkdir()
    with pytest.raises(ExportError, match="already exists"):
        export_dataset(source, tmp_path / "out", "lerobot")
    assert list((tmp_path / "out").iterdir()) == []


def test_lerobot_loads_the_export(tmp_path: Path, source: Path, demos: list[Demo]) -> None:
    pytest.importorskip("lerobot")
    from demoforge.data.export_lerobot import import_lerobot_dataset

    out = tmp_path / "lerobot"
    result = export_dataset(source, out, "lerobot", fps=10)
    assert (result.n_episodes, result.n_frames) == (3, sum(len(d) for d in demos))
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 10
    assert (out / "meta" / "stats.json").is_file() and not (out / "images").exists()
    dataset = import_lerobot_dataset()("demoforge/stack", root=out)
    assert dataset.num_episodes == 3 and dataset.num_frames == len(dataset) == 21
    first = len(demos[0])
    item = dataset[first + 4]  # episode 1, frame 4
    assert int(item["episode_index"]) == 1 and int(item["frame_index"]) == 4
    np.testing.assert_allclose(item["action"].numpy(), demos[1].actions[4], atol=1e-6)
    image = item["observation.images.agentview"].numpy()  # (3, H, W) floats in [0, 1]
    np.testing.assert_array_equal(
        np.rint(image * 255).astype(np.uint8).transpose(1, 2, 0), demos[1].images["agentview"][4]
    )
    provenance = json.loads((out / "meta" / "demoforge.json").read_text())
    assert [e["num_frames"] for e in provenance["episodes"]] == [5, 9, 7]


def test_the_readmes_lerobot_snippet_runs_silently(tmp_path: Path, source: Path) -> None:
    """Verbatim, on an export where it looks: the shapes, and nothing on stderr."""
    pytest.importorskip("lerobot")
    export_dataset(source, tmp_path / "export" / "stack-lerobot", "lerobot")
    done = run_python(readme_block("python", "LeRobotDataset"), tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["3", "torch.Size([9])", "torch.Size([8])"]
    assert done.stderr == ""


def test_the_loader_imports_after_perception_hid_a_broken_torchvision() -> None:
    """Perception hides a torchvision it cannot import from transformers; the lerobot loader,
    which needs torchvision's Python part, must still get it (in a fresh interpreter)."""
    pytest.importorskip("lerobot")
    pytest.importorskip("transformers")
    script = (
        "from demoforge.perception.deps import require_transformers\n"
        "require_transformers('a test')\n"
        "from demoforge.data.export_lerobot import import_lerobot_dataset\n"
        "import_lerobot_dataset()\n"
        "import torchvision.transforms\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]


def test_one_training_step_of_lerobots_act_on_the_export(tmp_path: Path, source: Path) -> None:
    """lerobot's own ACT, fed what the paper's is (camera images and the robot's state)."""
    pytest.importorskip("lerobot")
    import torch

    from demoforge import make_torchvision_importable
    from demoforge.data.export_lerobot import import_lerobot_dataset

    make_torchvision_importable()  # ACT's backbone is torchvision's resnet18
    from lerobot.configs.types import FeatureType
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
    from lerobot.datasets.utils import dataset_to_policy_features
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    out = tmp_path / "lerobot"
    export_dataset(source, out, "lerobot", fps=10)
    meta = LeRobotDatasetMetadata("demoforge/stack", root=out)
    features = dataset_to_policy_features(meta.features)
    seen = {k: f for k, f in features.items() if f.type in (FeatureType.STATE, FeatureType.VISUAL)}
    assert set(seen) == {"observation.state", "observation.images.agentview"}
    config = ACTConfig(
        input_features=seen,
        output_features={k: f for k, f in features.items() if f.type is FeatureType.ACTION},
        chunk_size=4, n_action_steps=4, dim_model=32, n_heads=2, dim_feedforward=64,
        n_encoder_layers=1, n_decoder_layers=1, latent_dim=8,
        pretrained_backbone_weights=None, device="cpu",
    )  # fmt: skip
    torch.manual_seed(0)
    policy = ACTPolicy(config)
    preprocess, _ = make_pre_post_processors(config, dataset_stats=meta.stats)
    chunk = {"action": [i / meta.fps for i in range(config.chunk_size)]}
    dataset = import_lerobot_dataset()("demoforge/stack", root=out, delta_timestamps=chunk)
    batch = preprocess(next(iter(torch.utils.data.DataLoader(dataset, batch_size=4))))
    assert batch["action"].shape == (4, 4, 8) and batch["action_is_pad"].shape == (4, 4)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    before = [p.detach().clone() for p in policy.parameters()]
    policy.train()
    loss, terms = policy.forward(batch)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
    assert torch.isfinite(loss) and terms["l1_loss"] > 0
    moved = [not torch.equal(a, p) for a, p in zip(before, policy.parameters(), strict=True)]
    assert sum(moved) > len(moved) // 2


def test_lerobot_video_export(tmp_path: Path, source: Path, demos: list[Demo]) -> None:
    pytest.importorskip("lerobot")
    av = pytest.importorskip("av")
    from demoforge.data.export_lerobot import import_lerobot_dataset

    out = tmp_path / "video"
    export_dataset(source, out, "lerobot", video=True)
    dataset = import_lerobot_dataset()("demoforge/stack", root=out)
    assert dataset.meta.video_keys == ["observation.images.agentview"]
    assert dataset.num_frames == sum(len(d) for d in demos)
    videos = sorted((out / "videos").rglob("*.mp4"))
    assert videos
    frames = 0
    for path in videos:
        with av.open(str(path)) as container:
            frames += sum(1 for _ in container.decode(video=0))
    assert frames == sum(len(d) for d in demos)


@pytest.mark.slow
def test_a_20_demo_run_exports_to_lerobot(tmp_path: Path) -> None:
    """The issue's check: a real 20-demo run (with images) loads in LeRobotDataset."""
    pytest.importorskip("lerobot")
    from demoforge.data.export_lerobot import import_lerobot_dataset
    from demoforge.data.hdf5_layout import dataset_summary

    def cli(*args: str | Path) -> None:
        done = subprocess.run(
            [sys.executable, "-m", "demoforge", *map(str, args)],
            capture_output=True,
            text=True,
            timeout=900,
        )
        assert done.returncode == 0, done.stderr

    cli("record", "--task", "stack", "--num", "1", "--seed", "0", "--out", tmp_path / "s.hdf5")
    run = tmp_path / "run"
    cli("generate", "--task", "stack", "--source", tmp_path / "s.hdf5", "--num-demos", "20",
        "--out", run, "--images")  # fmt: skip
    cli("export", run / "demos.hdf5", "--format", "lerobot", "--out", tmp_path / "lr")
    summary = dataset_summary(run / "demos.hdf5")
    dataset = import_lerobot_dataset()("demoforge/stack", root=tmp_path / "lr")
    assert dataset.num_episodes == summary.n_demos == 20
    assert dataset.num_frames == len(dataset) == summary.total_steps
    assert dataset[len(dataset) - 1]["observation.images.overview"].shape[0] == 3
