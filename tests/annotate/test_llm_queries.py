import json
from collections.abc import Callable
from pathlib import Path

import pytest

from demoforge.annotate.llm_queries import annotation_query, image_steps, keyframe_query
from demoforge.annotate.summary import home_rotation
from demoforge.core.demo import Demo
from demoforge.data.hdf5_layout import read_demo
from demoforge.llm.prompts import load_prompt


@pytest.fixture
def demo(source_file: Callable[[str, int], Path]) -> Demo:
    return read_demo(source_file("stack", 0), 0)


def _object_steps(text: str) -> list[int]:
    rows = [json.loads(line) for line in text.splitlines() if line.startswith('{"t"')]
    return [row["t"] for row in rows if set(row) == {"t", "objects"}]


def test_query_2_gives_object_poses_at_every_selected_step_and_images_at_some(
    demo: Demo,
) -> None:
    steps = list(range(10, 120, 10))  # 11 selected steps
    query = annotation_query(
        load_prompt("annotation"),
        demo,
        steps,
        task_description="Stack.",
        home=home_rotation(demo),
        max_images=3,
    )
    assert _object_steps(query.user) == steps
    assert query.image_steps == (10, 60, 110)  # first, middle, last selected
    assert "timesteps 10, 60, 110, in that order" in query.user
    assert [m.role for m in query.messages(demo, "overview")] == ["system", "user"]
    assert len(query.messages(demo, "overview")[1].images) == 3


def test_image_steps_keep_all_steps_up_to_the_cap() -> None:
    assert image_steps([3, 7], 8) == (3, 7)
    assert image_steps(list(range(9)), 8) == (0, 1, 2, 3, 4, 5, 6, 8)


def test_query_1_shows_the_first_and_last_images(demo: Demo) -> None:
    query = keyframe_query(
        load_prompt("keyframes"),
        demo,
        [0, 5, len(demo) - 1],
        task_description="Stack.",
        home=home_rotation(demo),
        every=5,
    )
    assert query.image_steps == (0, len(demo) - 1)
    rows = [json.loads(line) for line in query.user.splitlines() if line.startswith('{"t"')]
    assert [row["t"] for row in rows] == [0, 5, len(demo) - 1]
