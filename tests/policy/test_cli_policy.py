"""``demoforge train`` and ``demoforge evaluate`` as a user meets them: real processes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from clitools import assert_one_error_line, run_cli

pytest.importorskip("torch")


def test_help_loads_no_torch() -> None:
    code = (
        "import sys; import demoforge.policy; from demoforge.cli import main\n"
        "sys.argv = ['demoforge', '--help']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "train" in result.stdout and "evaluate" in result.stdout


@pytest.fixture(scope="module")
def cli_policy(stack_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "policy"
    result = run_cli(
        "train", "--data", stack_run / "demos.hdf5", "--out", out, "--num-demos", "2",
        "--epochs", "1", "--chunk-size", "10", "--threads", "1",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "trained on 2 demos" in result.stdout and "samples/s" in result.stdout
    assert "policy mlp" in result.stdout and "for 1 epoch in" in result.stdout
    return out


def test_train_then_evaluate_ensemble_json(cli_policy: Path, stack_run: Path) -> None:
    result = run_cli(
        "evaluate", "--task", "stack", "--agent", "ensemble", "--policy", cli_policy,
        "--annotations", stack_run, "--episodes", "1", "--seeds", "0,1", "--max-steps", "30",
        "--rejoin", "--window", "3", "--moved-distance", "0", "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["seeds"] == [0, 1] and len(report["episodes"]) == 2
    assert "switches" in report["episodes"][0]["log"]


def test_evaluate_table(cli_policy: Path) -> None:
    result = run_cli(
        "evaluate", "--task", "stack-walking", "--agent", "il", "--policy", cli_policy,
        "--episodes", "1", "--max-steps", "20", "--temporal", "exponential",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    # one seed has no spread to show: no "± 0.0"
    assert "il on stack-walking: success 0.0 % over 1 seed x 1 episode" in result.stdout
    assert "±" not in result.stdout


def test_policy_for_another_task_is_one_line(cli_policy: Path) -> None:
    result = run_cli(
        "evaluate", "--task", "pick-place", "--agent", "il", "--policy", cli_policy,
        "--episodes", "1",
    )  # fmt: skip
    assert_one_error_line(result, "task 'pick-place' gives 28 values")


def test_corrupt_checkpoint_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "policy.pt"
    bad.write_bytes(b"PK\x03\x04 this is not a checkpoint")
    result = run_cli(
        "evaluate", "--task", "stack", "--agent", "il", "--policy", bad, "--episodes", "1"
    )
    assert_one_error_line(result, "is not readable (corrupt or truncated?)")


def test_bad_settings_are_one_line(cli_policy: Path, stack_run: Path) -> None:
    assert_one_error_line(
        run_cli("evaluate", "--task", "stack", "--agent", "ensemble", "--policy", cli_policy,
            "--episodes", "1"),
        "--agent ensemble needs --annotations",
    )  # fmt: skip
    assert_one_error_line(
        run_cli("evaluate", "--task", "stack", "--agent", "ff", "--annotations", stack_run,
            "--episodes", "1", "--seeds", "a"),
        "--seeds takes non-negative integers",
    )  # fmt: skip
    assert_one_error_line(
        run_cli("train", "--data", stack_run / "demos.hdf5", "--out", cli_policy),
        "already holds a policy; pass --force",
    )
    assert_one_error_line(
        run_cli("train", "--data", stack_run / "demos.hdf5", "--out", cli_policy.parent / "x",
            "--policy", "atc"),
        "unknown policy 'atc'; did you mean 'act'? (policies: mlp, act, vision)",
    )  # fmt: skip
    assert_one_error_line(
        run_cli("train", "--data", stack_run / "demos.hdf5", "--out", cli_policy.parent / "x",
            "--kl-weight", "1"),
        "--kl-weight is a setting of --policy act, not mlp",
    )  # fmt: skip
    assert_one_error_line(
        run_cli("train", "--data", stack_run / "demos.hdf5", "--out", cli_policy.parent / "x",
            "--policy", "act", "--position-head", "mlp"),
        "--position-head is a setting of --policy mlp and --policy vision, not act",
    )  # fmt: skip
    assert_one_error_line(
        run_cli("train", "--data", stack_run / "demos.hdf5", "--out", cli_policy.parent / "x",
            "--policy", "vision", "--no-images"),
        "VisionConfig sees camera images and the robot's own state only",
    )  # fmt: skip


def test_missing_torch_names_the_extra(tmp_path: Path) -> None:
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "from demoforge.cli import main\n"
        f"sys.argv = ['demoforge', 'train', '--data', {str(tmp_path / 'd.hdf5')!r}, "
        f"'--out', {str(tmp_path / 'p')!r}]\n"
        "main()\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert_one_error_line(result, "pip install -e '.[il]'")
