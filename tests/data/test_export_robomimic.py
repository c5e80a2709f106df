"""`export --format robomimic`: a faithful copy with rewards, dones, masks and next_obs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from clitools import readme_block, run_python
from demoforge.core.demo import Demo
from demoforge.data import iter_demos, write_demos
from demoforge.data.export_common import export_dataset
from demoforge.errors import DatasetError, ExportError

from .factories import make_demo, same_rotations

N_DEMOS = 10


@pytest.fixture(scope="module")
def demos() -> list[Demo]:
    rng = np.random.default_rng(4)
    made = [make_demo(rng, n_steps=int(rng.integers(5, 12))) for _ in range(N_DEMOS)]
    made[3] = make_demo(rng, n_steps=7, success=False)
    return made


@pytest.fixture(scope="module")
def source(tmp_path_factory: pytest.TempPathFactory, demos: list[Demo]) -> Path:
    path = tmp_path_factory.mktemp("src") / "demos.hdf5"
    write_demos(path, demos, {"task": "stack", "simulator": "pybullet"}, np.random.default_rng(0))
    return path


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory, source: Path) -> Path:
    out = tmp_path_factory.mktemp("exp") / "robomimic"
    result = export_dataset(source, out, "robomimic")
    assert result.n_episodes == N_DEMOS
    return out / "demos.hdf5"


def test_round_trip_keeps_every_demo(exported: Path, demos: list[Demo]) -> None:
    back = list(iter_demos(exported))
    assert len(back) == len(demos)
    for a, b in zip(demos, back, strict=True):
        np.testing.assert_allclose(b.eef_poses[:, :3], a.eef_poses[:, :3], atol=1e-12)
        assert same_rotations(b.eef_poses[:, 3:], a.eef_poses[:, 3:])
        np.testing.assert_allclose(b.actions[:, :3], a.actions[:, :3], atol=1e-12)
        np.testing.assert_array_equal(b.actions[:, 7], a.actions[:, 7])
        np.testing.assert_array_equal(b.images["agentview"], a.images["agentview"])
        assert b.success == a.success
        assert b.scene.to_json() == a.scene.to_json()


def test_rewards_dones_and_masks(exported: Path, demos: list[Demo]) -> None:
    with h5py.File(exported, "r") as f:
        names = [f"demo_{i}" for i in range(N_DEMOS)]
        for name, demo in zip(names, demos, strict=True):
            rewards, dones = f[f"data/{name}/rewards"][()], f[f"data/{name}/dones"][()]
            assert rewards.shape == dones.shape == (len(demo),)
            assert rewards[-1] == (1.0 if demo.success else 0.0) and not rewards[:-1].any()
            assert dones[-1] == 1 and not dones[:-1].any()
        masks = {k: sorted(n.decode() for n in f[f"mask/{k}"][()]) for k in f["mask"]}
        env_args = json.loads(f["data"].attrs["env_args"])
        total = int(f["data"].attrs["total"])
    assert sorted(masks["train"] + masks["valid"]) == sorted(names)
    assert not set(masks["train"]) & set(masks["valid"])
    assert len(masks["valid"]) == 1  # 10 % of 10
    assert masks["successful"] == sorted(n for n, d in zip(names, demos, strict=True) if d.success)
    assert env_args["env_name"] == "stack" and env_args["env_kwargs"]["simulator"] == "pybullet"
    assert total == sum(len(d) for d in demos)


def test_next_obs_is_the_following_observation(exported: Path) -> None:
    expected = {"robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "object"}
    with h5py.File(exported, "r") as f:
        for name in f["data"]:
            obs, nxt = f[f"data/{name}/obs"], f[f"data/{name}/next_obs"]
            assert expected | {"agentview_image"} == set(obs) == set(nxt)
            for key in obs:
                now, later = obs[key][()], nxt[key][()]
                assert later.shape == now.shape and later.dtype == now.dtype
                np.testing.assert_array_equal(later[:-1], now[1:])
                np.testing.assert_array_equal(later[-1], now[-1])


def test_without_next_obs(tmp_path: Path, source: Path) -> None:
    export_dataset(source, tmp_path / "plain", "robomimic", next_obs=False)
    with h5py.File(tmp_path / "plain" / "demos.hdf5", "r") as f:
        assert "next_obs" not in f["data/demo_0"]


def test_existing_out_is_refused_and_untouched(tmp_path: Path, source: Path) -> None:
    out = tmp_path / "taken"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(ExportError, match="already exists; choose a new --out"):
        export_dataset(source, out, "robomimic")
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    assert (out / "keep.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def empty_dataset(path: Path) -> Path:
    with h5py.File(path, "w") as f:
        f.create_group("data").attrs["env_args"] = json.dumps({"env_name": "stack"})
    return path


def test_dataset_without_demos_is_refused(tmp_path: Path) -> None:
    source = empty_dataset(tmp_path / "empty.hdf5")
    with pytest.raises(ExportError, match="holds no demos; there is nothing to export"):
        export_dataset(source, tmp_path / "out", "robomimic")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.hdf5"]


def test_missing_source_and_bad_options(tmp_path: Path, source: Path) -> None:
    with pytest.raises(DatasetError, match="not found"):
        export_dataset(tmp_path / "nope.hdf5", tmp_path / "out", "robomimic")
    with pytest.raises(ExportError, match="unknown export format 'csv'; choose one of"):
        export_dataset(source, tmp_path / "out", "csv")
    with pytest.raises(ExportError, match="--video applies to --format lerobot only"):
        export_dataset(source, tmp_path / "out", "robomimic", video=True)
    assert list(tmp_path.iterdir()) == []


def test_a_failure_mid_export_leaves_nothing(
    tmp_path: Path, source: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from demoforge.data import export_robomimic

    def broken(path: Path) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(export_robomimic, "add_next_obs", broken)
    with pytest.raises(OSError, match="disk full"):
        export_dataset(source, tmp_path / "out", "robomimic")
    assert list(tmp_path.iterdir()) == []


def run_cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "demoforge", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_errors_are_one_line(tmp_path: Path, source: Path) -> None:
    (tmp_path / "taken").mkdir()
    empty = empty_dataset(tmp_path / "empty.hdf5")
    for args, message in (
        ((source, "--format", "robomimic", "--out", tmp_path / "taken"), "already exists"),
        ((empty, "--format", "robomimic", "--out", tmp_path / "new"), "holds no demos"),
    ):
        result = run_cli("export", *args)
        assert result.returncode == 2, result.stderr
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and message in lines[0], result.stderr
        assert "Traceback" not in result.stderr
    assert not (tmp_path / "new").exists() and list((tmp_path / "taken").iterdir()) == []


def test_cli_exports_a_run_folder(tmp_path: Path, source: Path) -> None:
    result = run_cli("export", source.parent, "--format", "robomimic", "--out", tmp_path / "o")
    assert result.returncode == 0, result.stderr
    assert f"exported {N_DEMOS} episodes" in result.stdout
    assert (tmp_path / "o" / "demos.hdf5").is_file()


def test_the_readmes_robomimic_snippet_runs_silently(tmp_path: Path, source: Path) -> None:
    """Verbatim, on an export where it looks: its samples, and nothing on stderr at exit."""
    pytest.importorskip("robomimic", reason="robomimic's loader: scripts/install-robomimic.sh")
    pytest.importorskip("termcolor", reason="robomimic's loader: scripts/install-robomimic.sh")
    export_dataset(source, tmp_path / "export" / "stack-robomimic", "robomimic")
    done = run_python(readme_block("python", "SequenceDataset"), tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1].endswith(" (10, 8)")
    assert done.stderr == ""
