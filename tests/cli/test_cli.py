"""The command line as a user meets it: real processes, real files."""

from __future__ import annotations

import csv
import importlib.util
import json
import shlex
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from clitools import assert_one_error_line, readme_block, run_cli
from demoforge.data.hdf5_layout import read_demo


@pytest.fixture(scope="module")
def pick_place_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rec") / "pp.hdf5"
    result = run_cli("record", "--task", "pick-place", "--num", "1", "--seed", "0", "--out", out)
    assert result.returncode == 0, result.stderr
    return out


def test_help_and_tasks_load_no_simulator() -> None:
    code = (
        "import sys; from demoforge.cli import app; import demoforge.envs; "
        "heavy = ('pybullet', 'panda_gym', 'torch', 'openai'); "
        "print(any(m.startswith(heavy) for m in sys.modules))"
    )
    assert (
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip()
        == "False"
    )
    result = run_cli("tasks", "--json")
    assert result.returncode == 0
    tasks = {t["name"]: t for t in json.loads(result.stdout)}
    assert {"pick-place", "stack", "stack-flipped", "stack-walking"} <= set(tasks)
    assert tasks["stack"]["objects"] == ["blue_block", "green_block", "goal_region"]
    assert tasks["stack"]["simulator"] == "pybullet" and tasks["stack"]["simulator_installed"]
    robosuite = importlib.util.find_spec("robosuite") is not None
    assert tasks["coffee"]["simulator_installed"] is robosuite


def test_tasks_say_how_to_install_a_missing_simulator(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from demoforge.cli import main
    from demoforge.envs import registry

    monkeypatch.setattr(registry, "simulator_installed", lambda s: s.simulator != "robosuite")
    monkeypatch.setenv("COLUMNS", "200")
    with pytest.raises(SystemExit) as stop:
        main(["tasks"])
        raise SystemExit(0)
    listing = capsys.readouterr().out
    assert stop.value.code == 0
    assert "robosuite (not installed)" in listing and "pybullet (not installed)" not in listing
    assert "The robosuite tasks need robosuite: bash scripts/install-robosuite.sh" in listing


def test_tasks_at_80_columns_show_every_name_whole(monkeypatch: pytest.MonkeyPatch) -> None:
    """The names a user types (tasks, objects) are never cut, and a task takes a few lines."""
    from demoforge.envs.registry import task_names, task_spec

    monkeypatch.setenv("COLUMNS", "80")
    result = run_cli("tasks")
    assert result.returncode == 0, result.stderr
    words = set(result.stdout.replace(",", " ").split())
    specs = [task_spec(name) for name in task_names()]
    assert {s.name for s in specs} <= words
    assert {o for s in specs for o in s.object_names} <= words
    assert "…" not in result.stdout
    assert len(result.stdout.splitlines()) <= 6 * len(specs) + 3


def test_record_inspect_replay(pick_place_file: Path) -> None:
    result = run_cli("inspect", pick_place_file, "--json")
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert info["demos"] == 1 and info["task"] == "pick-place" and info["successful"] == 1
    assert "overview" in info["cameras"]
    result = run_cli("replay", pick_place_file, "--task", "pick-place", "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["replay_successes"] == 1


def test_output_is_plain_robomimic_layout(pick_place_file: Path) -> None:
    with h5py.File(pick_place_file, "r") as f:
        data = f["data"]
        assert json.loads(data.attrs["env_args"])["env_name"] == "pick-place"
        demo = data["demo_0"]
        n = int(demo.attrs["num_samples"])
        assert data.attrs["total"] == n
        assert demo["actions"].shape == (n, 8)
        assert demo["datagen_info/eef_pose"].shape == (n, 4, 4)
        assert demo["datagen_info/object_poses/green_block"].shape == (n, 4, 4)
        assert demo["obs/overview_image"].dtype == np.uint8
        assert demo["obs/overview_image"].compression == "gzip"
        assert list(f["mask/successful"][()]) == [b"demo_0"]


def _write_csv(path: Path, rows: list[list[float]], header: list[str]) -> Path:
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def test_import_trajectory_replays_to_success(pick_place_file: Path, tmp_path: Path) -> None:
    demo = read_demo(pick_place_file, 0)
    rows = [[i * 0.04, *a[:3], a[7]] for i, a in enumerate(demo.actions)]
    traj = _write_csv(tmp_path / "traj.csv", rows, ["t", "x", "y", "z", "gripper"])
    scene = tmp_path / "scene.json"
    scene.write_text(
        json.dumps(
            {"objects": {k: p.position.tolist() for k, p in demo.scene.object_poses.items()}}
        )
    )
    out = tmp_path / "imported.hdf5"
    result = run_cli(
        "record", "--task", "pick-place", "--from-trajectory", traj, "--scene", scene, "--out", out
    )
    assert result.returncode == 0, result.stderr
    assert "succeeded" in result.stdout
    assert run_cli("replay", out, "--task", "pick-place").returncode == 0


REPO = Path(__file__).resolve().parents[2]


def test_the_readmes_trajectory_import_runs_as_written(tmp_path: Path) -> None:
    """The README's command, in a folder holding only the files it names, as shipped."""
    command = shlex.split(readme_block("bash", "--from-trajectory").replace("\\\n", " "))
    assert command[:4] == ["demoforge", "record", "--task", "pick-place"]
    for flag in ("--from-trajectory", "--scene"):
        named = Path(command[command.index(flag) + 1])
        assert (REPO / named).is_file(), f"the README's {flag} {named} does not ship"
        (tmp_path / named).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(REPO / named, tmp_path / named)
    result = run_cli(*command[1:], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "succeeded" in result.stdout and "NOT" not in result.stdout


def test_the_shipped_trajectory_is_remade_by_its_script(tmp_path: Path) -> None:
    example = REPO / "examples" / "trajectory_import"
    made = subprocess.run(
        [sys.executable, example / "make_files.py", "--out", tmp_path],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert made.returncode == 0, made.stderr
    for name in ("traj.csv", "scene.json"):
        assert (tmp_path / name).read_text() == (example / name).read_text(), name


BAD_CSVS = {
    "nan": (
        ["t", "x", "y", "z", "gripper"],
        [[0, 0.1, 0, 0.2, -1], [0.1, float("nan"), 0, 0.2, -1]],
        "line 3, column 'x': value 'nan' is not finite",
    ),
    "missing-columns": (["t", "x", "y"], [[0, 0.1, 0]], "missing"),
    "no-rows": (["t", "x", "y", "z", "gripper"], [], "no data rows"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSVS))
def test_bad_trajectory_gives_one_line_and_no_file(case: str, tmp_path: Path) -> None:
    header, rows, pattern = BAD_CSVS[case]
    traj = _write_csv(tmp_path / "t.csv", rows, header)
    scene = tmp_path / "scene.json"
    scene.write_text(
        json.dumps({"objects": {"green_block": [0.1, 0, 0.02], "goal_region": [0, 0.1, 0.02]}})
    )
    out = tmp_path / "out.hdf5"
    result = run_cli(
        "record", "--task", "pick-place", "--from-trajectory", traj, "--scene", scene, "--out", out
    )
    assert_one_error_line(result, pattern)
    assert sorted(tmp_path.iterdir()) == sorted([traj, scene])  # no output, no temp file


def test_scene_missing_an_object(tmp_path: Path) -> None:
    traj = _write_csv(
        tmp_path / "t.csv", [[0, 0, 0, 0.2, -1], [1, 0, 0, 0.1, 1]], ["t", "x", "y", "z", "gripper"]
    )
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps({"objects": {"green_block": [0.1, 0, 0.02]}}))
    out = tmp_path / "out.hdf5"
    result = run_cli(
        "record", "--task", "pick-place", "--from-trajectory", traj, "--scene", scene, "--out", out
    )
    assert_one_error_line(result, "goal_region")
    assert not out.exists()


def test_a_demo_missing_its_actions_is_refused_by_inspect_replay_and_generate(
    source_file: Callable[[str, int], Path], tmp_path: Path
) -> None:
    damaged = tmp_path / "damaged.hdf5"
    shutil.copy(source_file("stack", 0), damaged)
    with h5py.File(damaged, "a") as f:
        del f["data/demo_0/actions"]
    missing = "demo 'demo_0' has no dataset 'actions'"
    assert_one_error_line(run_cli("inspect", damaged), missing)
    assert_one_error_line(run_cli("replay", damaged, "--task", "stack"), missing)
    run = tmp_path / "run"
    generated = run_cli("generate", "--task", "stack", "--source", damaged, "--num-demos", "1",
                        "--out", run)  # fmt: skip
    assert_one_error_line(generated, missing)
    assert not run.exists()


def test_unknown_task(tmp_path: Path) -> None:
    out = tmp_path / "x.hdf5"
    assert_one_error_line(run_cli("record", "--task", "stak", "--out", out), "Did you mean 'stack'")
    assert not out.exists()


def test_missing_and_corrupt_hdf5(tmp_path: Path) -> None:
    assert_one_error_line(run_cli("inspect", tmp_path / "nope.hdf5"), "nope.hdf5")
    corrupt = tmp_path / "corrupt.hdf5"
    corrupt.write_bytes(np.random.default_rng(0).bytes(4096))
    assert_one_error_line(run_cli("inspect", corrupt), "corrupt.hdf5")
    assert_one_error_line(run_cli("replay", corrupt, "--task", "stack"), "corrupt.hdf5")


def test_replay_with_the_wrong_task(pick_place_file: Path) -> None:
    assert_one_error_line(run_cli("replay", pick_place_file, "--task", "stack"), "not 'stack'")


def test_existing_output_is_kept(pick_place_file: Path) -> None:
    before = pick_place_file.read_bytes()
    assert_one_error_line(
        run_cli("record", "--task", "pick-place", "--out", pick_place_file), "--force"
    )
    assert pick_place_file.read_bytes() == before


def test_generate_says_which_criteria_its_failed_rollouts_left_unmet(
    source_file: Callable[[str, int], Path], tmp_path: Path
) -> None:
    run = tmp_path / "run"
    source = source_file("stack-walking", 0)
    result = run_cli("generate", "--task", "stack-walking", "--source", source, "--num-demos", "3",
                     "--out", run)  # fmt: skip
    assert result.returncode == 0, result.stderr
    unmet = json.loads((run / "stats.json").read_text())["unmet_criteria"]
    assert unmet, "seed 0's run has failed rollouts"
    named = ", ".join(f"{name} {count}" for name, count in unmet.items())
    assert f"failed rollouts left unmet: {named}" in " ".join(result.stdout.split())
