"""The fuzz suite: every reader of outside data either gives valid data or raises our error.

Readers: HDF5 datasets and their attributes, trajectory CSV, scene JSON, RGB-D folders, LLM
replies at each step of F (query 1, query 2 and the repair) and of G, and robot set-up YAML.
Hypothesis mutates a valid input of each kind (or writes one from scratch); whatever comes out,
the reader returns its value or raises :class:`DemoforgeError`: never a traceback of another
type. Example counts are in :data:`EXAMPLES` (CI runs them all).
"""

from __future__ import annotations

import json
import math
import shutil
import string
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from PIL import Image

from demoforge.annotate.base import SourceRef
from demoforge.annotate.heuristic import HeuristicAnnotator
from demoforge.annotate.llm import LLMAnnotator, LLMAnnotatorConfig
from demoforge.core.annotation import AdaptationKind, Annotation
from demoforge.data import dataset_summary, iter_demos, read_demo
from demoforge.data.hdf5_layout import read_demo as read_one
from demoforge.data.scene_import import load_scene_objects
from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.data.trajectory_import import load_trajectory_csv
from demoforge.errors import DemoforgeError
from demoforge.llm.client import Reply
from demoforge.llm.parsing import parse_reply
from demoforge.llm.schemas import RetargetReply
from demoforge.llm.usage import CallUsage
from demoforge.perception.rgbd_folder import read_rgbd_folder
from demoforge.retarget.llm import reply_to_key_poses
from demoforge.robot.setup import load_setup

EXAMPLES = {
    "hdf5": 120,
    "csv": 250,
    "scene": 250,
    "rgbd": 120,
    "llm_f": 100,
    "llm_g": 250,
    "setup": 200,
}


def fuzzed(kind: str) -> Callable[[Any], Any]:
    return settings(
        max_examples=EXAMPLES[kind],
        deadline=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


@pytest.fixture(scope="module")
def scratch() -> Iterator[Path]:
    folder = Path(tempfile.mkdtemp(prefix="fuzz"))
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def _fresh(scratch: Path, name: str) -> Path:
    path = scratch / name
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()
    return path


# -- values -----------------------------------------------------------------------------------

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.sampled_from([0, 1, -1, 1e308, -1e-308, 0.5, 2**63]),
)
SCALARS = st.one_of(NUMBERS, st.text(max_size=20), st.booleans(), st.none())
JSON_VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=5)
    ),
    max_leaves=20,
)


def _json(value: Any) -> str:
    return json.dumps(value, allow_nan=True)


# -- HDF5 ------------------------------------------------------------------------------------

DATASET_KEYS = (
    "datagen_info/eef_pose",
    "datagen_info/target_pose",
    "datagen_info/gripper_action",
    "datagen_info/object_poses/green_block",
    "obs/robot0_gripper_qpos",
    "obs/overview_image",
    "actions",
)
DEMO_ATTRS = ("scene", "object_names", "num_samples", "success", "source")
ARRAYS = st.tuples(
    st.lists(st.integers(0, 6), min_size=0, max_size=4),
    st.sampled_from(["f8", "f4", "i4", "u1", "i8", "S3", "bool"]),
    st.sampled_from([0.0, np.nan, np.inf, 1.0, -3.0]),
)
ATTR_VALUES = st.one_of(
    JSON_VALUES.map(_json), st.text(max_size=30), st.integers(-5, 10**6), st.binary(max_size=20)
)
HDF5_CHANGES = st.lists(
    st.one_of(
        st.tuples(st.just("dataset"), st.sampled_from(DATASET_KEYS), ARRAYS),
        st.tuples(st.just("delete"), st.sampled_from(DATASET_KEYS), st.none()),
        st.tuples(st.just("attr"), st.sampled_from(DEMO_ATTRS), ATTR_VALUES),
        st.tuples(st.just("env_args"), st.none(), ATTR_VALUES),
    ),
    min_size=1,
    max_size=3,
)


@pytest.fixture(scope="module")
def pick_place(scratch: Path) -> Path:
    path = scratch / "pick-place.hdf5"
    write_source_dataset(path, "pick-place", record_expert_demos("pick-place", 1, 0), 0)
    return path


def _apply(f: h5py.File, change: tuple[str, Any, Any]) -> None:
    kind, key, value = change
    demo = f["data/demo_0"]
    if isinstance(value, str | bytes):  # h5py cannot store a NUL in a string attribute
        assume(("\x00" if isinstance(value, str) else b"\x00") not in value)
    if kind == "env_args":
        f["data"].attrs["env_args"] = value
    elif kind == "attr":
        demo.attrs[key] = value
    else:
        if key in demo:
            del demo[key]
        if kind == "dataset":
            shape, dtype, fill = value
            array = np.full(shape, fill if dtype[0] == "f" else 1).astype(dtype)
            demo.create_dataset(key, data=array)


@fuzzed("hdf5")
@given(changes=HDF5_CHANGES)
@example(changes=[("dataset", "datagen_info/gripper_action", ([0], "f8", 0.0))])  # found
def test_hdf5_readers(scratch: Path, pick_place: Path, changes: list[Any]) -> None:
    path = _fresh(scratch, "mutated.hdf5")
    shutil.copyfile(pick_place, path)
    with h5py.File(path, "a") as f:
        for change in changes:
            _apply(f, change)
    for reader in (lambda: read_demo(path, 0), lambda: list(iter_demos(path)),
                   lambda: dataset_summary(path)):  # fmt: skip
        try:
            reader()
        except DemoforgeError:
            pass


# -- trajectory CSV --------------------------------------------------------------------------

COLUMNS = ("t", "x", "y", "z", "gripper", "qx", "qy", "qz", "qw", "extra")
CELLS = st.one_of(NUMBERS.map(str), st.sampled_from(["", "nan", "inf", "-", "1e999", "x"]),
                  st.text(alphabet=string.printable, max_size=6))  # fmt: skip


@fuzzed("csv")
@given(
    header=st.lists(st.sampled_from(COLUMNS), min_size=0, max_size=10),
    rows=st.lists(st.lists(CELLS, max_size=11), max_size=8),
    raw=st.one_of(st.none(), st.binary(max_size=200)),
    widths=st.booleans(),
)
def test_trajectory_csv(
    scratch: Path, header: list[str], rows: list[list[str]], raw: bytes | None, widths: bool
) -> None:
    path = _fresh(scratch, "traj.csv")
    if raw is not None:
        path.write_bytes(raw)
    else:
        path.write_text("\n".join(",".join(r) for r in [header, *rows]) + "\n")
    try:
        trajectory = load_trajectory_csv(path, gripper_width=widths)
    except DemoforgeError:
        return
    assert np.isfinite(trajectory.poses).all() and np.all(np.diff(trajectory.times) > 0)


# -- scene JSON ------------------------------------------------------------------------------

POSES = st.one_of(st.lists(NUMBERS, max_size=8), JSON_VALUES)


@fuzzed("scene")
@given(
    document=st.one_of(
        JSON_VALUES,
        st.fixed_dictionaries(
            {
                "objects": st.dictionaries(
                    st.sampled_from(["green_block", "goal_region", "other", ""]), POSES, max_size=3
                )
            }
        ),
    ),  # fmt: skip
    subset=st.booleans(),
)
def test_scene_json(scratch: Path, document: Any, subset: bool) -> None:
    path = _fresh(scratch, "scene.json")
    path.write_text(_json(document))
    try:
        poses = load_scene_objects(path, ["green_block", "goal_region"], subset=subset)
    except DemoforgeError:
        return
    assert all(np.isfinite(p.position).all() for p in poses.values())


# -- RGB-D folders ---------------------------------------------------------------------------

CAMERA = {"width": 4, "height": 3, "fx": 5.0, "fy": 5.0, "cx": 2.0, "cy": 1.5,
          "pose": [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]}  # fmt: skip


def _rgbd_base(folder: Path) -> None:
    images = {"rgb": np.zeros((3, 4, 3), np.uint8), "depth": np.ones((3, 4), np.uint16)}
    for kind, image in images.items():
        (folder / kind / "cam").mkdir(parents=True)
        Image.fromarray(image).save(folder / kind / "cam" / "000000.png")


@fuzzed("rgbd")
@given(
    cameras=st.one_of(
        JSON_VALUES,
        st.fixed_dictionaries(
            {"cameras": st.dictionaries(st.sampled_from(["cam", "../cam", "x"]), st.one_of(
                st.just(CAMERA), st.dictionaries(st.sampled_from(sorted(CAMERA)), JSON_VALUES)),
                max_size=2)},
            optional={"overview": JSON_VALUES, "depth_scale": NUMBERS},
        ),
    ),
    frames=st.lists(st.lists(CELLS, max_size=4), max_size=4),
    header=st.sampled_from(["frame,t", "frame", "t,frame,x", ""]),
)  # fmt: skip
@example(cameras={"cameras": {"cam": CAMERA}}, frames=[["0.0", "0.0"]], header="frame")  # found
def test_rgbd_folder(scratch: Path, cameras: Any, frames: list[list[str]], header: str) -> None:
    folder = _fresh(scratch, "episode")
    _rgbd_base(folder)
    (folder / "cameras.json").write_text(_json(cameras))
    (folder / "frames.csv").write_text("\n".join([header, *(",".join(r) for r in frames)]))
    try:
        read_rgbd_folder(folder)
    except DemoforgeError:
        pass


# -- LLM replies: F (both queries and the repair) and G --------------------------------------

VECTORS = st.one_of(st.fixed_dictionaries({"x": NUMBERS, "y": NUMBERS, "z": NUMBERS}), JSON_VALUES)
KEY_POSE_REPLIES = st.fixed_dictionaries(
    {
        "timestep": st.one_of(st.integers(-5, 400), NUMBERS),
        "position_mm": VECTORS,
        "rotation_deg": VECTORS,
        "gripper": st.sampled_from(["open", "closed", "ajar"]),
        "objects": st.lists(st.sampled_from(["green_block", "goal_region", "nothing"]), max_size=3),
        "rule": st.fixed_dictionaries({
            "kind": st.sampled_from([k.value for k in AdaptationKind] + ["teleport"]),
            "object": st.sampled_from(["green_block", "goal_region", "nothing", None])}),
    }
)  # fmt: skip


def _reply_text(value: st.SearchStrategy[Any]) -> st.SearchStrategy[str]:
    """A reply as a model might send it: JSON, JSON in prose or a fence, or anything."""
    return st.one_of(
        value.map(_json),
        value.map(lambda v: f"Sure:\n```json\n{_json(v)}\n```"),
        st.text(max_size=80),
    )


QUERY_1 = _reply_text(st.one_of(
    st.fixed_dictionaries({"reasoning": st.text(max_size=5),
                           "timesteps": st.lists(st.integers(-10, 500), max_size=12)}),
    JSON_VALUES))  # fmt: skip
QUERY_2 = _reply_text(st.one_of(
    st.fixed_dictionaries({"reasoning": st.just("r"), "description": st.text(max_size=10),
                           "key_poses": st.lists(KEY_POSE_REPLIES, max_size=5)}),
    JSON_VALUES))  # fmt: skip


class ScriptedClient:
    """A STAND-IN for :class:`~demoforge.llm.client.LLMClient`: it parses given reply texts.

    The HTTP side is tested against a real server in tests/llm; here the replies' contents
    are what varies, so they go through the same parser and on to the method.
    """

    class config:  # noqa: N801 - what the annotator reads of the client's config
        model = "scripted"

    def __init__(self, texts: list[str]) -> None:
        self.texts = texts

    def complete(self, messages: Any, schema: Any, *, name: str, seed: int | None = None) -> Any:
        text = self.texts.pop(0)
        return Reply(parse_reply(text, schema), text, CallUsage(0, 0, 0.0, 0.0, False), False)

    def discard(self, reply: Any) -> None:
        pass


@pytest.fixture(scope="module")
def pick_place_demo(pick_place: Path) -> Any:
    return read_one(pick_place, 0)


@fuzzed("llm_f")
@given(replies=st.lists(st.tuples(QUERY_1, QUERY_2), min_size=2, max_size=2))
def test_llm_f_replies(pick_place_demo: Any, replies: list[tuple[str, str]]) -> None:
    client = ScriptedClient([text for pair in replies for text in pair])
    annotator = LLMAnnotator(
        client,  # type: ignore[arg-type]
        "Pick the green block and place it on the goal.",
        pick_place_demo.eef_pose(0).rotation,
        LLMAnnotatorConfig(max_attempts=2),
    )
    try:
        annotation = annotator.annotate(
            pick_place_demo, SourceRef("s", 0), np.random.default_rng(0)
        )
    except DemoforgeError:
        return
    poses = np.stack([k.pose for k in annotation.key_poses])
    assert np.isfinite(poses).all() and annotation.timesteps[-1] < len(pick_place_demo)


@pytest.fixture(scope="module")
def annotation(pick_place_demo: Any) -> Annotation:
    return HeuristicAnnotator().annotate(
        pick_place_demo, SourceRef("s", 0), np.random.default_rng(0)
    )


@fuzzed("llm_g")
@given(
    text=_reply_text(st.one_of(
        st.fixed_dictionaries({"reasoning": st.just("r"), "key_poses": st.lists(
            st.fixed_dictionaries({"index": st.integers(-1, 4), "position_mm": VECTORS,
                                   "rotation_deg": VECTORS}), max_size=4)}),
        JSON_VALUES))
)  # fmt: skip
def test_llm_g_replies(pick_place_demo: Any, annotation: Annotation, text: str) -> None:
    try:
        poses = reply_to_key_poses(
            parse_reply(text, RetargetReply), annotation, pick_place_demo.eef_pose(0).rotation
        )
    except DemoforgeError:
        return
    assert poses.shape[0] == len(annotation.key_poses) and np.isfinite(poses).all()


# -- robot set-up YAML -----------------------------------------------------------------------

SETUP = """\
driver: franka
host: 172.16.0.2
home: [0.45, 0.0, 0.35, 1.0, 0.0, 0.0, 0.0]
control_period: 0.04
limits:
  workspace: {low: [0.25, -0.35, 0.01], high: [0.75, 0.35, 0.6]}
  max_linear_speed: 0.2
  max_angular_speed: 0.8
  max_step: 0.02
  max_rotation_step: 0.2
cameras:
  - {name: overview, serial: "123622270123", pose: [1.2, 0.0, 0.8, 0.61, 0.61, -0.36, -0.36]}
"""
YAML_SCALARS = st.one_of(
    NUMBERS.map(lambda v: "nan" if isinstance(v, float) and math.isnan(v) else str(v)),
    st.sampled_from([".inf", "-.inf", ".nan", "null", "[]", "{}", "'x'", "~", "[1, 2]", "*a"]),
)
SETUP_VALUES = [line.split(": ", 1)[1] for line in SETUP.splitlines() if ": " in line]


@fuzzed("setup")
@given(
    changes=st.lists(st.tuples(st.sampled_from(SETUP_VALUES), YAML_SCALARS), max_size=3),
    raw=st.one_of(st.none(), st.text(max_size=120)),
)
def test_robot_setup_yaml(scratch: Path, changes: list[tuple[str, str]], raw: str | None) -> None:
    text = SETUP
    for old, new in changes:
        text = text.replace(old, new, 1)
    path = _fresh(scratch, "setup.yaml")
    path.write_text(raw if raw is not None else text)
    try:
        setup = load_setup(path)
    except DemoforgeError:
        return
    assert np.isfinite([*setup.limits.workspace.low, *setup.limits.workspace.high]).all()


def test_the_suite_covers_every_reader() -> None:
    readers = {name[len("test_") :] for name in globals() if name.startswith("test_")}
    assert {"hdf5_readers", "trajectory_csv", "scene_json", "rgbd_folder", "llm_f_replies",
            "llm_g_replies", "robot_setup_yaml"} <= readers  # fmt: skip
