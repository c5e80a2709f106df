"""``demoforge render``: the pixels generation made, new viewpoints, and bad datasets refused."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from clitools import assert_one_error_line, run_cli


@pytest.fixture(scope="module")
def runs(
    tmp_path_factory: pytest.TempPathFactory, source_file: Callable[[str, int], Path]
) -> dict[str, Path]:
    """Two runs of the same seed: one with images, one without."""
    root = tmp_path_factory.mktemp("render")
    made = {}
    for name, extra in (("images", ["--images"]), ("plain", [])):
        out = root / name
        result = run_cli(
            "generate", "--task", "stack", "--source", source_file("stack", 0),
            "--num-demos", "3", "--out", out, *extra,
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
        made[name] = out / "demos.hdf5"
    return made


def _images(path: Path, camera: str) -> list[np.ndarray]:
    with h5py.File(path, "r") as f:
        return [f[f"data/demo_{i}/obs/{camera}_image"][()] for i in range(len(f["data"]))]


def test_render_draws_the_pixels_generation_drew(runs: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "drawn.hdf5"
    result = run_cli("render", runs["plain"], "--out", out, "--workers", "2")
    assert result.returncode == 0, result.stderr
    assert "3 demos" in result.stdout
    made, drawn = _images(runs["images"], "overview"), _images(out, "overview")
    assert len(made) == len(drawn) == 3
    assert all(np.array_equal(a, b) for a, b in zip(made, drawn, strict=True))
    with h5py.File(runs["plain"], "r") as a, h5py.File(out, "r") as b:
        assert a["data"].attrs["env_args"] == b["data"].attrs["env_args"]
        assert all(list(a["mask"][k][()]) == list(b["mask"][k][()]) for k in a["mask"])


def test_a_second_camera_is_added_beside_the_first(runs: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "two.hdf5"
    result = run_cli(
        "render", runs["images"], "--camera", "side", "--camera-pose", "0.3,-0.8,0.5,-0.1,0,0.05",
        "--size", "64", "--out", out,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    side, overview = _images(out, "side"), _images(out, "overview")
    assert side[0].shape[1:] == (64, 64, 3) and len(side[0]) == len(overview[0])
    assert all(
        np.array_equal(a, b)
        for a, b in zip(overview, _images(runs["images"], "overview"), strict=True)
    )


def _bytes(path: Path) -> bytes:
    return path.read_bytes()


def test_a_demo_that_does_not_replay_is_refused(runs: dict[str, Path], tmp_path: Path) -> None:
    changed = tmp_path / "changed.hdf5"
    changed.write_bytes(_bytes(runs["plain"]))
    with h5py.File(changed, "r+") as f:
        # both records of the goals, so that the states no longer follow them
        f["data/demo_1/actions"][40:, 0] += 0.05
        f["data/demo_1/datagen_info/target_pose"][40:, 0, 3] += 0.05
    before = _bytes(changed)
    out = tmp_path / "out.hdf5"
    assert_one_error_line(run_cli("render", changed, "--out", out), "demo 1: its replay leaves")
    assert _bytes(changed) == before and not out.exists()
    assert list(tmp_path.iterdir()) == [changed]  # no temporary file left either


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        (["--camera", "overveiw"], "did you mean 'overview'?"),
        (["--camera-pose", "1,2,3"], "6 numbers"),
        (["--size", "4096"], "1 to 1024 px"),
    ],
)
def test_bad_settings_are_one_line(
    runs: dict[str, Path], tmp_path: Path, args: list[str], pattern: str
) -> None:
    assert_one_error_line(
        run_cli("render", runs["plain"], "--out", tmp_path / "o.hdf5", *args), pattern
    )


def test_a_corrupt_dataset_is_one_line_and_left_as_it_was(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    corrupt = tmp_path / "corrupt.hdf5"
    corrupt.write_bytes(_bytes(runs["plain"])[:5000])
    before = _bytes(corrupt)
    assert_one_error_line(run_cli("render", corrupt, "--out", tmp_path / "o.hdf5"), "corrupt")
    assert _bytes(corrupt) == before and not (tmp_path / "o.hdf5").exists()


def test_the_dataset_itself_is_never_the_output(runs: dict[str, Path]) -> None:
    before = _bytes(runs["plain"])
    assert_one_error_line(run_cli("render", runs["plain"], "--out", runs["plain"]), "new file")
    assert _bytes(runs["plain"]) == before


def test_an_existing_output_is_replaced_only_with_force(
    runs: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "existing.hdf5"
    out.write_bytes(b"a file of the user's")
    assert_one_error_line(run_cli("render", runs["plain"], "--out", out), "pass --force")
    assert out.read_bytes() == b"a file of the user's"
    result = run_cli("render", runs["plain"], "--out", out, "--force")
    assert result.returncode == 0, result.stderr
    assert len(_images(out, "overview")) == 3


def test_images_change_no_decision_of_the_run(runs: dict[str, Path]) -> None:
    """The same seed with and without --images: the same attempts, outcomes and actions."""
    from demoforge.data.hdf5_layout import iter_demos
    from demoforge.generate.store import RunStore

    def journal(run: Path) -> list[tuple[object, ...]]:
        records = RunStore(run.parent).records()
        arms: dict[str, int] = {}  # ids hash an annotation's creation time: number them instead
        return [
            (r.attempt, r.kind, arms.setdefault(r.annotation_id, len(arms)), r.scene_seed,
             r.success, r.failure)
            for r in records
        ]  # fmt: skip

    assert journal(runs["images"]) == journal(runs["plain"])
    for a, b in zip(iter_demos(runs["images"]), iter_demos(runs["plain"]), strict=True):
        assert np.array_equal(a.actions, b.actions) and np.array_equal(a.eef_poses, b.eef_poses)
