"""Every shell block of the README runs as written, in order, in a folder laid out like a clone.

Each ```bash block of README.md is one of three kinds:

- **set-up** (it installs, or it is the test command): not run here, since pip inside the
  tests would take minutes; ``test_ci_runs_the_set_up_blocks_verbatim`` checks that .ci/run
  runs each of its commands as written (an install script through ``scripts/setup.sh --all``);
- **not run**: its first line says it needs an API key or hardware (``# needs an API key``,
  ``# needs hardware``);
- **run**: every other block, verbatim, each in a fresh bash in the same folder after
  ``source .venv/bin/activate`` (the quick start's first line), as one user's shell session.

The ```python blocks (the export loaders) run in the same walk, with ``python -c``. Blocks
run in README order; a block whose test runs alone first runs the blocks before it. A block
that needs an optional package (lerobot, robomimic) skips where it is not installed. A block
that takes minutes (``LONG``) is a slow test, run in CI's full job; the blocks after it must
work with or without it.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from importlib.util import find_spec
from pathlib import Path

import h5py
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
FENCE = re.compile(r"^( *)```(\w+)\n(.*?)^\1```$", re.MULTILINE | re.DOTALL)
HEADING = re.compile(r"^#{1,3} (.+)$", re.MULTILINE)
NOT_RUN = re.compile(r"# needs (an API key|hardware)\b")
SETUP = re.compile(r"pip install|scripts/setup\.sh|scripts/install-|-m pytest")
# what a fresh clone holds (the tracked top level); each is linked into the walk's folder
CLONE = (".ci", "README.md", "benchmarks", "docs", "examples", "pyproject.toml", "scripts",
         "src", "tests")  # fmt: skip
# (words in a block, the modules it needs, how to install them)
REQUIRES = (
    ("--format lerobot", ("lerobot",), "scripts/install-lerobot.sh"),
    ("lerobot.datasets", ("lerobot",), "scripts/install-lerobot.sh"),
    ("robomimic.utils", ("robomimic", "termcolor"), "scripts/install-robomimic.sh"),
)
# (words in a block, why it is a slow test): blocks that take minutes as written
LONG = (("demoforge train ", "extends the run to 100 demos, trains, evaluates 200 episodes"),)


@dataclass(frozen=True)
class Block:
    """One fenced code block of the README."""

    id: str  # section slug and number within it, e.g. quick-start-2
    language: str
    code: str  # dedented

    @property
    def commands(self) -> list[str]:
        """Its command lines, comments and blank lines out, continuations joined."""
        joined = re.sub(r"\\\n\s*", " ", self.code)
        lines = (line.split("  #")[0].strip() for line in joined.splitlines())
        return [line for line in lines if line and not line.startswith("#")]

    @property
    def needs(self) -> str | None:
        """What its first line says it needs (an API key, hardware), if it says so."""
        found = NOT_RUN.match(self.code.splitlines()[0])
        return found.group(1) if found else None

    @property
    def kind(self) -> str:
        """``set-up``, ``not run`` or ``run``."""
        if self.language == "bash" and SETUP.search(self.code):
            return "set-up"
        return "not run" if self.needs else "run"

    @property
    def long(self) -> str | None:
        return next((why for words, why in LONG if words in self.code), None)

    def missing(self) -> str | None:
        """Why it cannot run here (an optional package not installed), if it cannot."""
        for words, modules, install in REQUIRES:
            if words in self.code and any(find_spec(m) is None for m in modules):
                return f"needs {', '.join(modules)}: {install}"
        return None


def readme_blocks() -> list[Block]:
    """The README's bash and python blocks, in order."""
    text = README.read_text()
    fences = list(FENCE.finditer(text))
    headings = [  # a comment line inside a block is no heading
        (m.start(), m.group(1))
        for m in HEADING.finditer(text)
        if not any(f.start() < m.start() < f.end() for f in fences)
    ]
    blocks: list[Block] = []
    counts: dict[str, int] = {}
    for found in fences:
        title = [t for start, t in headings if start < found.start()][-1]
        slug = re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-")
        counts[slug] = counts.get(slug, 0) + 1
        if found.group(2) in ("bash", "python"):
            code = textwrap.dedent(found.group(3))
            blocks.append(Block(f"{slug}-{counts[slug]}", found.group(2), code))
    return blocks


BLOCKS = readme_blocks()
RUN = [b for b in BLOCKS if b.kind == "run"]


class Walk:
    """The README's session: one folder, its blocks run in order, each one once."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.done: dict[str, subprocess.CompletedProcess[str]] = {}

    def through(self, block: Block) -> subprocess.CompletedProcess[str]:
        """Run ``block``, after any block before it that has not run (long ones aside)."""
        for earlier in RUN[: RUN.index(block)]:
            if earlier.id not in self.done and not earlier.long and not earlier.missing():
                self.check(earlier, self._run(earlier))
        return self._run(block)

    def _run(self, block: Block) -> subprocess.CompletedProcess[str]:
        if block.language == "bash":
            script = ["bash", "-euo", "pipefail", "-c", "source .venv/bin/activate\n" + block.code]
        else:
            script = [".venv/bin/python", "-c", block.code]
        self.done[block.id] = run_in_session(script, self.folder)
        return self.done[block.id]

    @staticmethod
    def check(block: Block, done: subprocess.CompletedProcess[str]) -> None:
        assert done.returncode == 0, f"{block.id}:\n{block.code}\n{output(done)}"


def run_in_session(script: list[str], folder: Path) -> subprocess.CompletedProcess[str]:
    """Run ``script`` in ``folder``; then end what it left running (a server started with &)."""
    env = {
        **os.environ,
        "HF_HOME": str(folder / ".hf"),  # lerobot's loader caches there: keep ~/.cache clean
        "XDG_CACHE_HOME": str(folder / ".cache"),  # the LLM reply cache too
        "MUJOCO_GL": "egl",
    }
    for key in ("OPENAI_API_KEY", "DEMOFORGE_LLM_API_KEY"):  # the blocks run need no key
        env.pop(key, None)
    out, err = folder / ".block-stdout", folder / ".block-stderr"
    with out.open("w") as stdout, err.open("w") as stderr:  # a background job keeps pipes open
        process = subprocess.Popen(
            script, cwd=folder, env=env, stdout=stdout, stderr=stderr, start_new_session=True
        )
        try:
            code = process.wait(timeout=1200)
        finally:
            try:
                os.killpg(process.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
    return subprocess.CompletedProcess(script, code, out.read_text(), err.read_text())


def output(done: subprocess.CompletedProcess[str]) -> str:
    return f"--- stdout\n{done.stdout}\n--- stderr\n{done.stderr}"


@pytest.fixture(scope="module")
def walk(tmp_path_factory: pytest.TempPathFactory) -> Walk:
    """A folder like a fresh clone, whose `.venv` is this interpreter's."""
    folder = tmp_path_factory.mktemp("clone")
    (folder / ".venv").symlink_to(Path(sys.prefix), target_is_directory=True)
    for name in CLONE:
        (folder / name).symlink_to(ROOT / name)
    return Walk(folder)


def _param(block: Block) -> object:
    marks = [pytest.mark.slow, pytest.mark.timeout(1800)] if block.long else []
    return pytest.param(block, id=block.id, marks=marks)


def test_every_block_is_run_set_up_or_marked_as_not_run() -> None:
    kinds = {b.id: b.kind for b in BLOCKS if b.language == "bash"}
    assert list(kinds.values()).count("set-up") == 4, kinds  # install x2, setup.sh, the tests
    assert {"quick-start-1", "quick-start-2", "export-report-video-1"} <= {b.id for b in RUN}
    uses = {"an API key": ("OPENAI_API_KEY", "--llm gpt"), "hardware": ("--robot", "--rgbd")}
    for block in BLOCKS:
        if block.kind == "not run":  # what it says it needs is what it uses
            assert any(word in block.code for word in uses[block.needs or ""]), block.code
        assert block.kind != "set-up" or block.language == "bash"


def test_ci_runs_the_set_up_blocks_verbatim() -> None:
    """.ci/run runs each set-up command as the README writes it; an install script through
    scripts/setup.sh --all, which .ci/run runs."""
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    setup = (ROOT / "scripts" / "setup.sh").read_text()
    assert "scripts/setup.sh --all" in ci
    for block in (b for b in BLOCKS if b.kind == "set-up"):
        for command in block.commands:
            script = shlex.split(command)[0]
            assert command in ci or (script.startswith("scripts/install-") and script in setup), (
                f"{block.id}: .ci/run does not run {command!r}"
            )


@pytest.mark.parametrize("block", [_param(b) for b in RUN])
def test_block_runs_as_written(block: Block, walk: Walk) -> None:
    if (missing := block.missing()) is not None:
        pytest.skip(missing)
    done = walk.through(block)
    assert done.returncode == 0, f"{block.code}\n{output(done)}"
    for path in EXPECTED.get(block.id, ()):
        assert (walk.folder / path).exists(), f"{block.id} made no {path}"


# what each block's own comments say it writes
EXPECTED = {
    "quick-start-1": ("stack.hdf5",),
    "quick-start-2": ("runs/stack/demos.hdf5",),
    "importing-your-own-trajectory-1": ("mine.hdf5",),
    "generating-with-an-llm-2": ("runs/fake/demos.hdf5",),
    "training-policies-on-generated-data-1": ("policies/stack/policy.pt",),
    "export-report-video-1": ("export/stack-robomimic/demos.hdf5",
                              "export/stack-lerobot/meta/info.json", "runs/stack/report.html"),
    "export-report-video-2": ("runs/stack-images/videos/demo_2.mp4",),
    "export-report-video-3": ("runs/stack-images/demos-256.hdf5",
                              "runs/stack-images/demos-side.hdf5"),
}  # fmt: skip


def _block(word: str) -> Block:
    (block,) = [b for b in RUN if word in b.code]
    return block


def test_the_renders_hold_the_cameras_asked_for(walk: Walk) -> None:
    block = _block("demoforge render ")
    walk.check(block, walk.done.get(block.id) or walk.through(block))
    with h5py.File(walk.folder / "runs" / "stack-images" / "demos-side.hdf5", "r") as f:
        assert {"overview_image", "side_image"} <= set(f["data/demo_0/obs"])
    with h5py.File(walk.folder / "runs" / "stack-images" / "demos-256.hdf5", "r") as f:
        assert f["data/demo_0/obs/overview_image"].shape[1:] == (256, 256, 3)


def _snippet_output(walk: Walk, word: str) -> str:
    """The last line the README's python block with ``word`` prints."""
    block = _block(word)
    if (missing := block.missing()) is not None:
        pytest.skip(missing)
    done = walk.done.get(block.id) or walk.through(block)
    walk.check(block, done)
    return done.stdout.strip().splitlines()[-1]


def test_the_lerobot_snippet_prints_the_runs_episodes(walk: Walk) -> None:
    episodes, state, action = _snippet_output(walk, "LeRobotDataset").split()
    with h5py.File(walk.folder / "runs" / "stack" / "demos.hdf5", "r") as f:
        assert int(episodes) == len(f["data"])  # the quick start's 20, or 100 once extended
    assert state == "torch.Size([9])" and action == "torch.Size([8])"


def test_the_robomimic_snippet_prints_its_samples(walk: Walk) -> None:
    samples, actions = _snippet_output(walk, "SequenceDataset").split(maxsplit=1)
    assert int(samples) > 20 and actions == "(10, 8)"
