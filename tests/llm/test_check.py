"""check_llm against the fake server, a half-capable server and an unreachable one."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from clitools import assert_one_error_line, run_cli
from demoforge.llm import LLMCheckReport, LLMConfig, LLMModelNotFound, LLMUnavailable, check_llm

from .fake_openai import RESPONDERS, FakeOpenAIServer, FakeReply, error, ok_json

FAKE_SCRIPT = Path(__file__).with_name("fake_openai.py")

Config = Callable[..., LLMConfig]


def test_everything_works(fake: FakeOpenAIServer, llm_config: Config, tmp_path: Path) -> None:
    report = check_llm(llm_config())
    assert isinstance(report, LLMCheckReport)
    assert report.ok and report.error is None
    assert (report.text_ok, report.structured_ok, report.images_ok) == (True, True, True)
    assert report.json_schema_supported is True
    assert report.model == "gpt-4o" and report.base_url == fake.base_url
    assert 0 < report.latency_s < 5
    assert report.to_dict()["ok"] is True
    text, image = fake.chat_requests
    assert "image_url" not in str(text.body) and "image_url" in str(image.body)
    check_llm(llm_config())
    assert len(fake.chat_requests) == 4  # never served from the cache
    assert not (tmp_path / "llm-cache").exists()


def test_reports_a_server_without_json_schema(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = RESPONDERS["json-object-only"]()
    report = check_llm(llm_config())
    assert report.ok and report.json_schema_supported is False


def test_reports_garbage(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = RESPONDERS["garbage"]()
    report = check_llm(llm_config())
    assert (report.text_ok, report.structured_ok, report.images_ok) == (True, False, False)
    assert report.error is not None and "text probe: reply is not JSON" in report.error


def test_reports_a_model_that_does_not_see_images(
    fake: FakeOpenAIServer, llm_config: Config
) -> None:
    fake.push(ok_json({"answer": "pong"}), ok_json({"colour": "blue"}))
    report = check_llm(llm_config())
    assert report.text_ok and report.structured_ok and not report.images_ok
    assert report.error == (
        "image probe: a red square was called 'blue'; the model may not see images"
    )


def test_reports_a_rejected_image(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.push(ok_json({"answer": "pong"}), error(400, "image input is not supported"))
    report = check_llm(llm_config())
    assert not report.images_ok and "image input is not supported" in (report.error or "")


def test_unknown_model_raises(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = lambda body: error(404, "model not found")
    with pytest.raises(LLMModelNotFound, match="'gpt-4o'"):
        check_llm(llm_config())


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_unreachable_url_fails_fast(llm_config: Config) -> None:
    url = f"http://127.0.0.1:{_closed_port()}/v1"
    start = time.perf_counter()
    with pytest.raises(LLMUnavailable, match=r"^could not reach the LLM at .* after 1 try: conn"):
        check_llm(llm_config(base_url=url, timeout_s=1.0, max_retries=4, backoff_s=5.0))
    assert time.perf_counter() - start < 1.0 + 2.0


def test_silent_server_fails_within_the_timeout(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.responder = lambda body: FakeReply(200, {}, delay_s=20)
    start = time.perf_counter()
    with pytest.raises(LLMUnavailable, match="after 1 try: timed out after 0.5 s"):
        check_llm(llm_config(timeout_s=0.5, max_retries=4))
    assert time.perf_counter() - start < 0.5 + 2.0
    assert len(fake.chat_requests) == 1


def test_tries_are_overridable(fake: FakeOpenAIServer, llm_config: Config) -> None:
    fake.push(error(503, "warming up"))
    assert check_llm(llm_config(), tries=2).ok
    with pytest.raises(ValueError, match="tries"):
        check_llm(llm_config(), tries=0)


def test_the_servers_words_are_printed_as_text_not_markup(fake: FakeOpenAIServer) -> None:
    words = "no images here [redacted] [bold]loud[/bold] [link=http://evil.example]click[/link]"
    fake.push(ok_json({"answer": "pong"}), error(400, words))
    done = run_cli(
        "llm-check", "--llm", "gpt-4o", "--llm-base-url", fake.base_url, "--llm-timeout", "5",
        cwd=None,
    )  # fmt: skip
    assert done.returncode == 1, done.stderr
    assert words in " ".join(done.stdout.split())


def test_llm_check_passes_against_the_readmes_fake_server() -> None:
    """``python tests/llm/fake_openai.py --port P --mode solve &``, then ``llm-check``."""
    port = _closed_port()
    server = subprocess.Popen(
        [sys.executable, FAKE_SCRIPT, "--port", str(port), "--mode", "solve"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert server.stdout is not None and "Ctrl-C stops it" in server.stdout.readline()
        url = f"http://127.0.0.1:{port}/v1"
        done = run_cli("llm-check", "--llm", "gpt-4o", "--llm-base-url", url, cwd=None)
    finally:
        server.terminate()
        _, logged = server.communicate(timeout=10)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "text yes, images yes, structured output yes" in " ".join(done.stdout.split())
    assert "Traceback" not in logged


def test_a_server_failing_on_the_request_is_reported_as_reached(
    fake: FakeOpenAIServer, llm_config: Config
) -> None:
    """The fake server answers a responder's exception as HTTP 500 naming it."""

    def fail(body: dict[str, object]) -> FakeReply:
        raise KeyError("pong")

    fake.responder = fail
    with pytest.raises(LLMUnavailable) as raised:
        check_llm(llm_config())
    message = str(raised.value)
    assert message.startswith(f"the LLM at {fake.base_url} failed after 1 try: HTTP 500: ")
    assert "KeyError: 'pong'" in message and "could not reach" not in message


def test_a_server_that_hangs_up_is_not_called_unreachable(
    fake: FakeOpenAIServer, llm_config: Config
) -> None:
    fake.responder = lambda body: FakeReply(hang_up=True)
    with pytest.raises(LLMUnavailable) as raised:
        check_llm(llm_config())
    assert str(raised.value) == (
        f"the LLM at {fake.base_url} failed after 1 try: it closed the connection without "
        "answering (the server's log may say why)"
    )


def test_advice_names_the_flag_a_user_types(
    fake: FakeOpenAIServer, llm_config: Config, monkeypatch: pytest.MonkeyPatch
) -> None:
    """--llm-base-url, not the config field base_url, in the no-key and unknown-model errors."""
    monkeypatch.delenv("DEMOFORGE_LLM_API_KEY")
    no_key = run_cli("llm-check", "--llm", "gpt-4o", cwd=None)
    assert_one_error_line(no_key, "or point --llm-base-url at a local server that needs none")
    fake.responder = lambda body: error(404, "model not found")
    with pytest.raises(LLMModelNotFound, match="that --llm-base-url ends in /v1"):
        check_llm(llm_config())
