"""The LLM names the task's objects, through the client, against a FAKE OpenAI server."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from clitools import run_cli
from demoforge.llm import LLMClient, LLMConfig, LLMResponseError
from demoforge.llm.schemas import SceneObject
from demoforge.perception.errors import PerceptionError
from demoforge.perception.frames import RGBDEpisode, RGBDFrame
from demoforge.perception.objects import detector_prompts, list_objects
from demoforge.perception.rgbd_folder import write_rgbd_folder
from demoforge.perception.sim.blocks import RenderedEpisode
from llm.fake_openai import (
    FakeOpenAIServer,
    ok,
    ok_json,
    request_images,
    request_texts,
    solver_responder,
)

IMAGE = np.full((24, 32, 3), 200, dtype=np.uint8)


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Iterator[FakeOpenAIServer]:
    """The FAKE server in its rule-based ``solve`` mode; a test key, the cache under tmp."""
    monkeypatch.setenv("DEMOFORGE_LLM_API_KEY", "sk-test")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    with FakeOpenAIServer(solver_responder()) as server:
        yield server


def _client(fake: FakeOpenAIServer, tmp_path: Path) -> LLMClient:
    config = LLMConfig(
        model="gpt-4o", base_url=fake.base_url, max_retries=1, cache_dir=tmp_path / "c"
    )
    return LLMClient(config)


def test_the_llm_names_the_objects_from_the_overview_image(
    fake: FakeOpenAIServer, tmp_path: Path
) -> None:
    with _client(fake, tmp_path) as client:
        prompts = list_objects(client, "stack the green block on the blue block", IMAGE)
    assert prompts == ["green block", "blue block"]
    (request,) = fake.chat_requests
    assert request.body is not None
    assert request.body["response_format"]["json_schema"]["name"] == "objects"
    assert "Task: stack the green block on the blue block" in "\n".join(request_texts(request.body))
    np.testing.assert_array_equal(request_images(request.body)[0], IMAGE)


def test_replies_without_objects_or_json_are_errors(fake: FakeOpenAIServer, tmp_path: Path) -> None:
    fake.push(ok_json({"reasoning": "I see a table.", "objects": []}), ok("no idea"))
    with _client(fake, tmp_path) as client:
        with pytest.raises(PerceptionError, match="the LLM named no objects"):
            list_objects(client, "tidy up", IMAGE)
        with pytest.raises(LLMResponseError, match="not JSON"):
            list_objects(client, "tidy up again", IMAGE)


def test_detector_prompts_put_the_colour_first_once() -> None:
    objects = [
        SceneObject(name="block", colour="green"),
        SceneObject(name="blue  bowl", colour="blue"),
        SceneObject(name="Block", colour="Green"),
        SceneObject(name=" ", colour="red"),
        SceneObject(name="table", colour=""),
    ]
    assert detector_prompts(objects) == ["green block", "blue bowl", "table"]


def test_perceive_asks_the_llm_when_no_objects_are_given(
    fake: FakeOpenAIServer, mug_episode: RenderedEpisode, tmp_path: Path
) -> None:
    episode = mug_episode.episode
    frames = [  # the recorded masks (a STAND-IN for the detector) under the LLM's name
        RGBDFrame(f.index, f.time, f.images, {c: {"red mug": m["mug"]} for c, m in f.masks.items()})
        for f in episode.frames[:2]
    ]
    write_rgbd_folder(tmp_path / "ep", RGBDEpisode(episode.cameras, frames, "cam0"))
    fake.push(ok_json({"reasoning": "A mug.", "objects": [{"name": "mug", "colour": "red"}]}))
    result = run_cli(
        "perceive",
        "--rgbd",
        tmp_path / "ep",
        "--llm",
        "gpt-4o",
        "--llm-base-url",
        fake.base_url,
        "--description",
        "put the mug away",
        "--masks",
        "recorded",
        "--json",
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["objects"] == ["red mug"] and report["objects_from_llm"] is True
    assert all("pose" in row for row in report["poses"]["red mug"])
    assert len(fake.chat_requests) == 1
