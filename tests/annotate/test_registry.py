"""Every registered annotator through the annotator contract, on a recorded demo.

The LLM annotator runs against the fake OpenAI-compatible server (its ``solve`` responder, a
stand-in that answers demoforge's own prompts by rule) over a real HTTP client.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from demoforge.annotate.base import SourceRef
from demoforge.annotate.registry import AnnotatorContext, annotator_entry, annotator_names
from demoforge.core.annotation import Annotation, AnnotationError, validate_against
from demoforge.data.hdf5_layout import read_demo
from demoforge.llm import LLMConfig
from demoforge.llm.client import LLMClient
from llm.fake_openai import RESPONDERS, FakeOpenAIServer


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LLMClient]:
    with FakeOpenAIServer(RESPONDERS["solve"]()) as server:
        config = LLMConfig(
            model="gpt-4o",
            base_url=server.base_url,
            cache_dir=tmp_path_factory.mktemp("llm-cache"),
        )
        with LLMClient(config) as made:
            yield made


@pytest.mark.parametrize("name", annotator_names())
def test_every_registered_annotator_keeps_the_contract(
    name: str, source_file: Callable[[str, int], Path], client: LLMClient
) -> None:
    demo = read_demo(source_file("stack", 0), 0)
    entry = annotator_entry(name)
    context = AnnotatorContext("stack", [demo], "Stack the green block on the blue one.", client)
    annotator = entry.make(context, np.random.default_rng(3))
    assert annotator.name == name
    source = SourceRef("recorded.hdf5", 0)
    annotation = annotator.annotate(demo, source, np.random.default_rng(7))
    validate_against(annotation, demo)
    assert annotation.timesteps[0] == 0 and annotation.timesteps[-1] == len(demo) - 1
    for key in annotation.key_poses:
        np.testing.assert_array_equal(key.pose, demo.eef_poses[key.timestep])
        assert set(key.objects) <= set(demo.object_poses)
    assert annotation.provenance.annotator == name
    assert (annotation.provenance.source_file, annotation.provenance.source_demo) == (
        "recorded.hdf5",
        0,
    )
    assert Annotation.model_validate_json(annotation.model_dump_json()) == annotation


def test_an_unknown_annotator_is_named_with_a_suggestion() -> None:
    with pytest.raises(AnnotationError, match="unknown annotator 'heuristc'; did you mean 'heur"):
        annotator_entry("heuristc")
