"""Reply text → validated object, or one clear LLMResponseError."""

from __future__ import annotations

import time

import pytest
from pydantic import BaseModel

from demoforge.llm import LLMResponseError
from demoforge.llm.parsing import extract_json, parse_reply
from demoforge.llm.schemas import NewKeyPose


class KeyframeSelection(BaseModel):
    timesteps: list[int]


@pytest.mark.parametrize(
    "text",
    [
        '{"timesteps": [1, 2]}',
        '  \n{"timesteps": [1, 2]}\n',
        'Sure!\n```json\n{"timesteps": [1, 2]}\n```\nHope that helps.',
        '```\n{"timesteps": [1, 2]}\n```',
        'The answer is {"timesteps": [1, 2]} as requested {not json}.',
        'Thinking {maybe} ... {"timesteps": [1, 2]}',
    ],
)
def test_accepts_plain_fenced_and_embedded_json(text: str) -> None:
    assert parse_reply(text, KeyframeSelection).timesteps == [1, 2]


def test_garbage_is_not_json() -> None:
    with pytest.raises(LLMResponseError, match=r"^reply is not JSON: 'I cannot do that") as info:
        parse_reply("I cannot do that.\nSorry.", KeyframeSelection)
    assert info.value.raw_text == "I cannot do that.\nSorry."


def test_wrong_types_name_the_field() -> None:
    with pytest.raises(
        LLMResponseError,
        match=r"^reply does not match KeyframeSelection: timesteps\.0: Input should be a valid "
        r"integer",
    ):
        parse_reply('{"timesteps": ["start"]}', KeyframeSelection)
    with pytest.raises(LLMResponseError, match=r"timesteps: Field required"):
        parse_reply('{"frames": [1]}', KeyframeSelection)


def test_non_objects_and_empty_replies() -> None:
    with pytest.raises(LLMResponseError, match=r"JSON but not an object \(list\)"):
        parse_reply("[1, 2]", KeyframeSelection)
    with pytest.raises(LLMResponseError, match="no text"):
        parse_reply(None, KeyframeSelection, finish_reason="content_filter")
    with pytest.raises(LLMResponseError, match="cut off.*max_tokens"):
        parse_reply('{"timesteps": [1, 2', KeyframeSelection, finish_reason="length")


def test_messages_are_one_line() -> None:
    with pytest.raises(LLMResponseError) as info:
        parse_reply("line one\nline two\n" * 50, KeyframeSelection)
    assert "\n" not in str(info.value) and len(str(info.value)) < 150


def test_extract_json_returns_the_first_object() -> None:
    assert extract_json('x {"a": 1} {"b": 2}') == {"a": 1}


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("{ " * 100_000, "not JSON"),  # 200 KB of braces: each start would read to the end
        ('{"a": ' * 30_000, "nested too deeply"),  # an object that never closes
        ("[" * 100_000, "nested too deeply"),  # Python's parser would recurse out of stack
        ('{"timesteps": [' + "1, " * 100_000 + "1]}", "characters long, over the"),
    ],
)
def test_hostile_replies_are_refused_in_linear_time(text: str, reason: str) -> None:
    start = time.perf_counter()
    with pytest.raises(LLMResponseError, match=reason) as error:
        parse_reply(text, KeyframeSelection)
    assert time.perf_counter() - start < 1.0
    assert "\n" not in str(error.value)


def test_nan_and_infinity_are_not_valid_numbers() -> None:
    with pytest.raises(LLMResponseError, match="position_mm.x: .*finite"):
        parse_reply(
            '{"index": 0, "position_mm": {"x": NaN, "y": 0, "z": 0}, '
            '"rotation_deg": {"x": 0, "y": 0, "z": Infinity}}',
            NewKeyPose,
        )
