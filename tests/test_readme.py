"""The README's examples run as written, in order, in a folder laid out like a fresh clone.

The quick start's commands, then the Export section's (export, report, then the images run
and its video), then its Python snippets that load the exports with lerobot's and
robomimic's own loaders: each block is taken from README.md verbatim.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
FENCE = re.compile(r"^( *)```(\w+)\n(.*?)^\1```$", re.MULTILINE | re.DOTALL)


def section(title: str) -> str:
    """The text of README section ``## title`` up to the next heading (its subsections out)."""
    text = README.read_text()
    start = text.index(f"\n## {title}\n") + 1
    following = re.compile(r"^#{1,3} ", re.MULTILINE).search(text, start + 1)
    return text[start : following.start() if following else None]


def blocks(title: str, language: str) -> list[str]:
    """The ``language`` code blocks of section ``title``, dedented, in order."""
    return [
        textwrap.dedent(code) for _, lang, code in FENCE.findall(section(title)) if lang == language
    ]


def run(script: list[str], folder: Path, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    """Run ``script`` (a command and its arguments) in ``folder`` as a user's shell would."""
    env = {
        **os.environ,
        "HF_HOME": str(folder / ".hf"),  # lerobot's loader caches there: keep ~/.cache clean
        "MUJOCO_GL": "egl",
    }
    return subprocess.run(
        script, cwd=folder, env=env, capture_output=True, text=True, timeout=timeout
    )


def run_bash(code: str, folder: Path) -> None:
    done = run(["bash", "-euo", "pipefail", "-c", code], folder)
    assert done.returncode == 0, f"{code}\n--- stdout\n{done.stdout}\n--- stderr\n{done.stderr}"


@pytest.fixture(scope="module")
def clone(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with the README's `.venv` (this interpreter's) where the quick start ran."""
    folder = tmp_path_factory.mktemp("clone")
    (folder / ".venv").symlink_to(Path(sys.prefix), target_is_directory=True)
    run_bash("\n".join(blocks("Quick start", "bash")), folder)  # one shell session, as a user's
    return folder


@pytest.fixture(scope="module")
def exported(clone: Path) -> Path:
    """The Export section's shell examples, in the quick start's (activated) shell."""
    pytest.importorskip("lerobot", reason="the LeRobot export needs scripts/install-lerobot.sh")
    for code in blocks("Export, report, video", "bash"):
        if "install-lerobot.sh" not in code:  # installing is the set-up's job, done already
            run_bash("source .venv/bin/activate\n" + code, clone)
    return clone


def test_the_readme_has_the_examples_this_file_runs() -> None:
    assert len(blocks("Quick start", "bash")) == 2
    assert len(blocks("Export, report, video", "bash")) == 4
    assert len(blocks("Export, report, video", "python")) == 2


def test_quick_start_runs_as_written(clone: Path) -> None:
    assert (clone / "stack.hdf5").is_file()
    assert (clone / "runs" / "stack" / "demos.hdf5").is_file()


def test_export_report_and_video_run_as_written(exported: Path) -> None:
    assert (exported / "export" / "stack-robomimic" / "demos.hdf5").is_file()
    assert (exported / "export" / "stack-lerobot" / "meta" / "info.json").is_file()
    assert (exported / "runs" / "stack" / "report.html").is_file()
    assert (exported / "runs" / "stack-images" / "videos" / "demo_2.mp4").stat().st_size > 0
    with h5py.File(exported / "runs" / "stack-images" / "demos-side.hdf5", "r") as f:
        assert {"overview_image", "side_image"} <= set(f["data/demo_0/obs"])
    with h5py.File(exported / "runs" / "stack-images" / "demos-256.hdf5", "r") as f:
        assert f["data/demo_0/obs/overview_image"].shape[1:] == (256, 256, 3)


def _snippet(word: str) -> str:
    (code,) = [c for c in blocks("Export, report, video", "python") if word in c]
    return code


def test_lerobot_loading_snippet_runs_verbatim(exported: Path) -> None:
    done = run([sys.executable, "-c", _snippet("LeRobotDataset")], exported)
    assert done.returncode == 0, done.stderr
    episodes, state, action = done.stdout.split()
    assert int(episodes) == 20  # the quick start generates 20
    assert state == "torch.Size([9])" and action == "torch.Size([8])"


def test_robomimic_loading_snippet_runs_verbatim(exported: Path) -> None:
    pytest.importorskip("robomimic", reason="robomimic's loader: scripts/install-robomimic.sh")
    pytest.importorskip("termcolor", reason="robomimic's loader: scripts/install-robomimic.sh")
    done = run([sys.executable, "-c", _snippet("SequenceDataset")], exported)
    assert done.returncode == 0, done.stderr
    samples, actions = done.stdout.strip().splitlines()[-1].split(maxsplit=1)
    assert int(samples) > 20 and actions == "(10, 8)"
