"""LLMClient against the fake server: wire format, fallbacks, retries, errors, usage."""

from __future__ import annotations

import base64
import io
import json
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from pydantic import BaseModel

from clitools import assert_one_error_line, run_cli
from demoforge.llm import (
    ChatMessage,
    LLMAuthError,
    LLMClient,
    LLMConfig,
    LLMModelNotFound,
    LLMRequestError,
    LLMResponseError,
    LLMUnavailable,
)
from demoforge.llm.config import api_key_from_env
from demoforge.llm.request import MODES, build_request

from .conftest import SECRET
from .fake_openai import FakeOpenAIServer, FakeReply, error, ok, ok_json

Config = Callable[..., LLMConfig]


class KeyframeSelection(BaseModel):
    timesteps: list[int]


GOOD = ok_json({"timesteps": [0, 5, 9]})
ASK = [ChatMessage("system", "You annotate demos."), ChatMessage("user", "Which timesteps?")]


def _always(reply: FakeReply) -> Callable[[dict[str, Any]], FakeReply]:
    return lambda body: reply


def _client(config: LLMConfig, delays: list[float] | None = None) -> LLMClient:
    sleep = delays.append if delays is not None else time.sleep
    return LLMClient(config, sleep=sleep, rng=np.random.default_rng(0))


def _ask(client: LLMClient, seed: int | None = 0) -> Any:
    return client.complete(ASK, KeyframeSelection, name="keyframes", seed=seed)


def test_wire_format(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = _always(GOOD)
    image = np.random.default_rng(0).integers(0, 256, (8, 12, 3), dtype=np.uint8)
    messages = [ASK[0], ChatMessage("user", "Which timesteps?", images=(image,))]
    client = _client(llm_config(temperature=0.3, max_tokens=50))
    reply = client.complete(messages, KeyframeSelection, name="keyframes", seed=7)
    assert reply.parsed.timesteps == [0, 5, 9] and not reply.cached
    [request] = fake.chat_requests
    body = request.body
    assert body is not None
    assert (body["model"], body["temperature"], body["seed"], body["max_tokens"]) == (
        "gpt-4o",
        0.3,
        7,
        50,
    )
    assert body["messages"][0] == {"role": "system", "content": "You annotate demos."}
    text, picture = body["messages"][1]["content"]
    assert text == {"type": "text", "text": "Which timesteps?"}
    url = picture["image_url"]["url"]
    assert url.startswith("data:image/png;base64,")
    decoded = Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1])))
    np.testing.assert_array_equal(np.asarray(decoded), image)
    assert body["response_format"] == {
        "type": "json_schema",
        "json_schema": {
            "name": "keyframes",
            "schema": KeyframeSelection.model_json_schema(),
            "strict": False,
        },
    }
    assert request.headers["authorization"] == f"Bearer {SECRET}"
    assert client.json_schema_supported is True


def test_unset_options_are_not_sent(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = _always(GOOD)
    _ask(_client(llm_config(temperature=None)), seed=None)
    body = fake.chat_requests[0].body or {}
    assert not {"temperature", "seed", "max_tokens"} & set(body)


@pytest.mark.parametrize(
    "rejection",
    [
        error(400, "response_format json_schema is not supported by this model"),
        error(400, "Invalid parameter", param="response_format"),
        error(422, "unprocessable"),
        error(501, "not implemented"),
    ],
)
def test_falls_back_to_json_object(
    fake: FakeOpenAIServer, llm_config: Config, rejection: FakeReply
) -> None:
    fake.responder = _always(GOOD)
    fake.push(rejection)
    client = _client(llm_config())
    assert _ask(client).parsed.timesteps == [0, 5, 9]
    first, second = (r.body or {} for r in fake.chat_requests)
    assert first["response_format"]["type"] == "json_schema"
    assert second["response_format"] == {"type": "json_object"}
    system = second["messages"][0]
    assert system["role"] == "system" and system["content"].startswith("You annotate demos.")
    assert json.dumps(KeyframeSelection.model_json_schema()) in system["content"]
    assert "schema name: keyframes" in system["content"]
    assert client.json_schema_supported is False
    _ask(client, seed=1)  # remembered: straight to json_object
    assert len(fake.chat_requests) == 3
    assert (fake.chat_requests[2].body or {})["response_format"] == {"type": "json_object"}


def test_fallback_adds_a_system_message_and_ends_at_plain_text(
    fake: FakeOpenAIServer, llm_config: Config
) -> None:
    fake.responder = _always(GOOD)
    fake.push(error(400, "json_schema unsupported"), error(400, "response_format unsupported"))
    client = _client(llm_config())
    client.complete([ASK[1]], KeyframeSelection, name="keyframes")
    last = fake.chat_requests[-1].body or {}
    assert len(fake.chat_requests) == 3 and "response_format" not in last
    assert (
        last["messages"][0]["role"] == "system" and "JSON schema" in last["messages"][0]["content"]
    )
    assert last["messages"][1] == {"role": "user", "content": "Which timesteps?"}


def test_other_bad_requests_are_not_retried(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = _always(error(400, "context length exceeded"))
    with pytest.raises(LLMRequestError, match=r"rejected the request \(HTTP 400: context length"):
        _ask(_client(llm_config()))
    assert len(fake.chat_requests) == 1


def test_retries_429_and_500_then_succeeds(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = _always(GOOD)
    fake.push(error(429, "slow down", headers={"Retry-After": "0.3"}), error(500, "oops"))
    delays: list[float] = []
    client = _client(llm_config(backoff_s=0.01, backoff_max_s=1.0), delays)
    assert _ask(client).parsed.timesteps == [0, 5, 9]
    assert len(fake.chat_requests) == 3
    assert delays[0] == pytest.approx(0.3)  # Retry-After honoured
    assert 0.01 <= delays[1] <= 0.02  # backoff_s * 2**1, with equal jitter


def test_retry_after_ms_and_the_cap(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = _always(GOOD)
    fake.push(
        error(429, "a", headers={"retry-after-ms": "40"}),
        error(503, "b", headers={"Retry-After": "100"}),
    )
    delays: list[float] = []
    _ask(_client(llm_config(backoff_s=0.0, backoff_max_s=0.5), delays))
    assert delays == [pytest.approx(0.04), 0.5]


def test_retries_run_out(
    fake: FakeOpenAIServer, llm_config: Config, caplog: pytest.LogCaptureFixture
) -> None:
    fake.responder = _always(error(500, "internal error"))
    caplog.set_level(logging.WARNING, logger="demoforge.llm")
    with pytest.raises(LLMUnavailable) as info:
        _ask(_client(llm_config(max_retries=2)))
    assert str(info.value) == (
        f"the LLM at {fake.base_url} failed after 3 tries: HTTP 500: internal error"
    )
    assert len(fake.chat_requests) == 3
    assert "retry 2/2" in caplog.text and SECRET not in caplog.text


def test_timeouts_are_retried_then_unavailable(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = _always(FakeReply(200, {}, delay_s=3.0))
    start = time.perf_counter()
    with pytest.raises(LLMUnavailable, match=r"after 2 tries: timed out after 0.3 s$"):
        _ask(_client(llm_config(timeout_s=0.3, max_retries=1)))
    assert time.perf_counter() - start < 2 * 0.3 + 1.0
    assert len(fake.chat_requests) == 2


def test_connection_refused(llm_config: Config) -> None:
    with FakeOpenAIServer() as gone:
        url = gone.base_url
    with pytest.raises(LLMUnavailable, match=r"after 2 tries: connection failed \(.*refused"):
        _ask(_client(llm_config(base_url=url, max_retries=1)))


@pytest.mark.parametrize(
    ("reply", "match"),
    [
        (ok("Sorry, I can't help with that."), r"^reply is not JSON: \"Sorry"),
        (ok_json({"timesteps": ["start"]}), r"timesteps\.0: Input should be a valid integer"),
        (ok_json({"frames": [1]}), r"^reply does not match KeyframeSelection: timesteps: Field"),
        (FakeReply(200, "<html>proxy</html>"), r"not a chat completion: '<html>proxy</html>'"),
        (FakeReply(200, {"choices": []}), "not a chat completion"),
    ],
)
def test_bad_replies(
    fake: FakeOpenAIServer, llm_config: Config, reply: FakeReply, match: str
) -> None:
    fake.responder = _always(reply)
    with pytest.raises(LLMResponseError, match=match):
        _ask(_client(llm_config()))
    assert len(fake.chat_requests) == 1  # a bad reply is the caller's to retry


@pytest.mark.parametrize("status", [401, 403])
def test_auth_errors_are_not_retried(
    fake: FakeOpenAIServer, llm_config: Config, status: int
) -> None:
    fake.responder = _always(error(status, f"Incorrect API key provided: {SECRET}"))
    with pytest.raises(LLMAuthError, match="set DEMOFORGE_LLM_API_KEY or OPENAI_API_KEY") as info:
        _ask(_client(llm_config()))
    assert len(fake.chat_requests) == 1
    assert SECRET not in str(info.value) and "[redacted]" in str(info.value)
    assert info.value.__cause__ is None


def test_unknown_model(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = _always(error(404, "The model `gpt-9` does not exist"))
    with pytest.raises(LLMModelNotFound, match=r"^model 'gpt-9' not found at http://127\.0\.0\.1"):
        _ask(_client(llm_config(model="gpt-9")))
    assert len(fake.chat_requests) == 1


def test_no_key_for_openai_fails_at_construction(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DEMOFORGE_LLM_API_KEY")
    with pytest.raises(LLMAuthError, match="DEMOFORGE_LLM_API_KEY or OPENAI_API_KEY"):
        LLMClient(LLMConfig())


def test_local_server_without_a_key(
    fake: FakeOpenAIServer, llm_config: Config, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DEMOFORGE_LLM_API_KEY")
    fake.responder = _always(GOOD)
    _ask(_client(llm_config()))
    assert fake.chat_requests[0].headers["authorization"] == "Bearer not-needed"


@pytest.mark.parametrize(
    ("url", "sent"),
    [
        ("http://10.1.2.3:8000/v1", False),
        ("http://llm.example.org/v1", False),
        ("http://127.0.0.1:8000/v1", True),
        ("http://localhost:11434/v1", True),
        ("http://[::1]:8080/v1", True),
        ("https://llm.example.org/v1", True),
    ],
)
def test_a_key_goes_over_plain_http_only_to_this_machine(url: str, sent: bool) -> None:
    if sent:
        assert api_key_from_env(LLMConfig(base_url=url)) == SECRET
    else:
        with pytest.raises(LLMAuthError, match="refusing to send DEMOFORGE_LLM_API_KEY in clear"):
            LLMClient(LLMConfig(base_url=url))
        assert api_key_from_env(LLMConfig(base_url=url, credentials_over_http=True)) == SECRET


def test_without_a_key_any_server_is_fine(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DEMOFORGE_LLM_API_KEY")
    assert api_key_from_env(LLMConfig(base_url="http://10.1.2.3/v1")) == "not-needed"


def test_the_refusal_is_one_line_on_the_command_line() -> None:
    done = run_cli("llm-check", "--llm-base-url", "http://10.1.2.3:8000/v1")
    assert_one_error_line(done, "--llm-key-over-http")


def test_usage_and_cost_add_up(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = _always(ok_json({"timesteps": [1]}, prompt_tokens=1200, completion_tokens=300))
    client = _client(llm_config())
    replies = [_ask(client, seed=s) for s in range(3)]
    per_call = (1200 * 2.50 + 300 * 10.00) / 1e6
    for reply in replies:
        assert (reply.usage.prompt_tokens, reply.usage.completion_tokens) == (1200, 300)
        assert reply.usage.cost_usd == pytest.approx(per_call) and reply.usage.seconds > 0
    _ask(client, seed=0)  # a cache hit: free
    totals = client.usage.to_dict()
    assert (totals["calls"], totals["cached_calls"]) == (4, 1)
    assert (totals["prompt_tokens"], totals["completion_tokens"]) == (3600, 900)
    assert totals["cost_usd"] == pytest.approx(3 * per_call)
    assert totals["unknown_cost_calls"] == 0


def test_unpriced_models_have_unknown_cost(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = _always(GOOD)
    client = _client(llm_config(model="llama3.2-vision"))
    assert _ask(client).usage.cost_usd is None
    assert client.usage.cost_usd == 0.0 and client.usage.unknown_cost_calls == 1


def test_garbage_still_counts_its_tokens(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = _always(ok("nope", prompt_tokens=10, completion_tokens=2))
    client = _client(llm_config())
    with pytest.raises(LLMResponseError):
        _ask(client)
    assert (client.usage.calls, client.usage.prompt_tokens) == (1, 10)


def test_schema_name_is_checked(llm_config: Config) -> None:
    with pytest.raises(ValueError, match="schema name must match"):
        _client(llm_config()).complete(ASK, KeyframeSelection, name="key frames")


def test_a_later_422_is_not_taken_for_missing_json_schema(
    fake: FakeOpenAIServer, llm_config: Config
) -> None:
    fake.responder = _always(GOOD)
    client = _client(llm_config())
    _ask(client)
    fake.push(error(422, "temperature out of range"))
    with pytest.raises(LLMRequestError, match="HTTP 422: temperature out of range"):
        _ask(client, seed=1)
    assert client.json_schema_supported is True


def test_an_unwritable_cache_does_not_lose_the_reply(
    fake: FakeOpenAIServer,
    llm_config: Config,
    tmp_path: Path,
    caplog: pytest.LogCaptureFixture,
) -> None:
    fake.responder = _always(GOOD)
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("")
    assert _ask(_client(llm_config(cache_dir=blocker))).parsed.timesteps == [0, 5, 9]
    assert "could not write the LLM cache" in caplog.text


@pytest.mark.parametrize("mode", MODES)
def test_build_request_per_mode(llm_config: Config, mode: str) -> None:
    wire = [{"role": "user", "content": "hi"}]
    request = build_request(llm_config(), mode, wire, KeyframeSelection, "keyframes", 3)
    assert request["seed"] == 3 and request["temperature"] == 0.7
    has_format = "response_format" in request
    assert has_format == (mode != "text")
    assert (request["messages"] == wire) == (mode == "json_schema")
    assert wire == [{"role": "user", "content": "hi"}]
    with pytest.raises(ValueError, match="mode must be one of"):
        build_request(llm_config(), "xml", wire, KeyframeSelection, "keyframes", 3)
