"""A FAKE OpenAI-compatible HTTP server: a stand-in for OpenAI, vLLM, Ollama or llama.cpp.

Nothing here is a language model. :class:`FakeOpenAIServer` listens on ``127.0.0.1`` (an
ephemeral port by default), serves ``POST /v1/chat/completions`` and ``GET /v1/models``,
records every request (method, path, headers, JSON body) and answers each chat request
with whatever its *responder* returns: a :class:`FakeReply` (status, body, headers,
delay). Scripted replies queued with :meth:`FakeOpenAIServer.push` are served first, in
order; the responder answers once the queue is empty.

Run it as a script to point a real client at it (serves until Ctrl-C)::

    python tests/llm/fake_openai.py --port 8765 --mode echo

Modes live in :data:`RESPONDERS` (mode name -> factory of a responder); add one there.
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import random
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

FAKE_MODELS = ("gpt-4o", "gpt-4o-mini", "fake-local-model")


@dataclass(frozen=True)
class FakeReply:
    """One HTTP answer: ``body`` is sent as JSON when it is a dict, verbatim when a str.

    ``hang_up``: close the connection without answering, as a server that crashed does.
    """

    status: int = 200
    body: dict[str, Any] | str = field(default_factory=dict)
    headers: dict[str, str] = field(default_factory=dict)
    delay_s: float = 0.0
    hang_up: bool = False


@dataclass(frozen=True)
class RecordedRequest:
    """A request the server received; ``headers`` keys are lower case."""

    method: str
    path: str
    headers: dict[str, str]
    body: dict[str, Any] | None


Responder = Callable[[dict[str, Any]], FakeReply]


def completion_body(
    content: str | None,
    *,
    model: str = "gpt-4o",
    prompt_tokens: int = 100,
    completion_tokens: int = 20,
    finish_reason: str = "stop",
) -> dict[str, Any]:
    """An OpenAI-shaped ``chat.completion`` body with one choice and token usage."""
    return {
        "id": "chatcmpl-fake",
        "object": "chat.completion",
        "created": int(time.time()),
        "model": model,
        "choices": [
            {
                "index": 0,
                "message": {"role": "assistant", "content": content},
                "finish_reason": finish_reason,
            }
        ],
        "usage": {
            "prompt_tokens": prompt_tokens,
            "completion_tokens": completion_tokens,
            "total_tokens": prompt_tokens + completion_tokens,
        },
    }


def ok(content: str, **kwargs: Any) -> FakeReply:
    """A 200 reply whose assistant message is ``content``."""
    return FakeReply(200, completion_body(content, **kwargs))


def ok_json(obj: dict[str, Any], **kwargs: Any) -> FakeReply:
    """A 200 reply whose assistant message is ``obj`` as JSON text."""
    return ok(json.dumps(obj), **kwargs)


def error(
    status: int, message: str, *, headers: dict[str, str] | None = None, **fields: Any
) -> FakeReply:
    """An OpenAI-shaped error reply: ``{"error": {"message": ..., ...}}``."""
    body = {"error": {"message": message, "type": "fake_error", "code": None, **fields}}
    return FakeReply(status, body, headers or {})


# -- what a request contains ------------------------------------------------------------


def request_texts(body: dict[str, Any]) -> list[str]:
    """Every text part of every message, in order."""
    texts: list[str] = []
    for message in body.get("messages", []):
        content = message.get("content")
        if isinstance(content, str):
            texts.append(content)
        elif isinstance(content, list):
            texts += [p.get("text", "") for p in content if p.get("type") == "text"]
    return texts


def request_images(body: dict[str, Any]) -> list[Any]:
    """Every image of every message, decoded from its data URL to an HxWxC uint8 array."""
    import numpy as np
    from PIL import Image

    images = []
    for message in body.get("messages", []):
        content = message.get("content")
        for part in content if isinstance(content, list) else []:
            if part.get("type") == "image_url":
                url = part["image_url"]["url"]
                data = base64.b64decode(url.split(",", 1)[1])
                images.append(np.asarray(Image.open(io.BytesIO(data))))
    return images


def colour_name(image: Any) -> str:
    """The name of an image's mean colour (red, green, blue, white, black or grey)."""
    r, g, b = (float(v) for v in image[..., :3].reshape(-1, 3).mean(axis=0))
    if max(r, g, b) - min(r, g, b) < 40:
        return "white" if r > 200 else "black" if r < 50 else "grey"
    return ("red", "green", "blue")[max(range(3), key=lambda i: (r, g, b)[i])]


def request_schema(body: dict[str, Any]) -> dict[str, Any] | None:
    """The JSON schema the request asks for: its ``json_schema`` response_format, else the
    first JSON object with ``properties`` in a system message (json_object / text modes).
    """
    fmt = body.get("response_format") or {}
    if fmt.get("type") == "json_schema":
        schema: dict[str, Any] = fmt["json_schema"]["schema"]
        return schema
    decoder = json.JSONDecoder()
    for message in body.get("messages", []):
        text = message.get("content")
        if message.get("role") != "system" or not isinstance(text, str):
            continue
        for start in (i for i, c in enumerate(text) if c == "{"):
            try:
                value, _ = decoder.raw_decode(text, start)
            except json.JSONDecodeError:
                continue
            if isinstance(value, dict) and "properties" in value:
                return value
    return None


def fill_schema(schema: dict[str, Any], text: str) -> Any:
    """A minimal instance of a JSON schema: strings are ``text``, numbers 0, arrays empty."""
    defs = schema.get("$defs", {})

    def fill(node: dict[str, Any]) -> Any:
        if "$ref" in node:
            return fill(defs[node["$ref"].rsplit("/", 1)[1]])
        if "anyOf" in node:
            return fill(node["anyOf"][0])
        if "enum" in node:
            return node["enum"][0]
        kind = node.get("type", "object")
        if kind == "object":
            props = node.get("properties", {})
            return {k: fill(v) for k, v in props.items() if k in node.get("required", props)}
        return {"string": text, "integer": 0, "number": 0.0, "boolean": False}.get(kind, [])

    return fill(schema)


# -- responders --------------------------------------------------------------------------


def echo_responder() -> Responder:
    """Answer with a minimal object conforming to the schema the request asks for.

    String fields carry the mean colour of the first image when there is one (a crude
    vision stand-in, enough for ``check_llm``'s red-square probe), else the last text.
    Without a schema the answer is ``{"echo": <last text>}``.
    """

    def respond(body: dict[str, Any]) -> FakeReply:
        images = request_images(body)
        texts = request_texts(body)
        text = colour_name(images[0]) if images else (texts[-1] if texts else "")
        schema = request_schema(body)
        return ok_json(fill_schema(schema, text) if schema else {"echo": text})

    return respond


def json_object_only_responder() -> Responder:
    """Like ``echo``, but reject ``json_schema`` response formats with a 400 (old servers)."""
    echo = echo_responder()

    def respond(body: dict[str, Any]) -> FakeReply:
        if (body.get("response_format") or {}).get("type") == "json_schema":
            return error(400, "response_format.type 'json_schema' is not supported")
        return echo(body)

    return respond


def constant_responder(reply: FakeReply) -> Callable[[], Responder]:
    """A factory of a responder that always gives ``reply``."""
    return lambda: lambda body: reply


def _solve(body: dict[str, Any]) -> str:
    try:
        from .solver import solve
    except ImportError:  # run as a script: the solver sits beside this file on sys.path
        from solver import solve  # type: ignore[no-redef]
    return solve(body)


def _is_check_probe(body: dict[str, Any]) -> bool:
    """Whether ``body`` is one of ``demoforge llm-check``'s two probes."""
    from demoforge.llm.check import Pong, SquareColour

    schema = request_schema(body)
    return schema is not None and schema.get("title") in (Pong.__name__, SquareColour.__name__)


def solver_responder() -> Responder:
    """Answer demoforge's own queries correctly, by rule (see ``solver.py``): a stand-in.

    ``llm-check``'s probes are answered as ``echo`` answers them (it names the red square).
    """
    echo = echo_responder()
    return lambda body: echo(body) if _is_check_probe(body) else ok_json(json.loads(_solve(body)))


def half_garbage_responder() -> Responder:
    """Like ``solve``, but half of the chat requests (drawn at random, seeded) get garbage."""
    coin = random.Random(0)
    lock = threading.Lock()

    def respond(body: dict[str, Any]) -> FakeReply:
        with lock:
            garbage = coin.random() < 0.5
        return ok("The answer is forty-two.") if garbage else ok_json(json.loads(_solve(body)))

    return respond


RESPONDERS: dict[str, Callable[[], Responder]] = {
    "solve": solver_responder,
    "half-garbage": half_garbage_responder,
    "echo": echo_responder,
    "json-object-only": json_object_only_responder,
    "garbage": constant_responder(ok("I am not JSON, sorry.")),
    "rate-limit": constant_responder(error(429, "rate limited", headers={"Retry-After": "1"})),
    "server-error": constant_responder(error(500, "internal error")),
    "unauthorized": constant_responder(error(401, "invalid api key")),
}


# -- the server --------------------------------------------------------------------------


class FakeOpenAIServer:
    """A FAKE OpenAI-compatible server (a stand-in for tests), run in a daemon thread.

    Use as a context manager; :attr:`base_url` is ``http://127.0.0.1:<port>/v1``.
    """

    def __init__(
        self, responder: Responder | None = None, *, host: str = "127.0.0.1", port: int = 0
    ) -> None:
        self.responder = responder or echo_responder()
        self.requests: list[RecordedRequest] = []
        self._queue: deque[FakeReply] = deque()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._httpd = ThreadingHTTPServer((host, port), _make_handler(self))
        self._httpd.daemon_threads = True
        self._httpd.block_on_close = False
        self._thread = threading.Thread(target=self._serve, daemon=True)

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._httpd.server_address[1])

    @property
    def base_url(self) -> str:
        """The OpenAI-style base URL (ends in ``/v1``)."""
        return f"http://127.0.0.1:{self.port}/v1"

    @property
    def chat_requests(self) -> list[RecordedRequest]:
        """The recorded ``POST /v1/chat/completions`` requests."""
        return [r for r in self.requests if r.path.endswith("/chat/completions")]

    def push(self, *replies: FakeReply) -> None:
        """Queue scripted replies, served (in order) before the responder is asked."""
        with self._lock:
            self._queue.extend(replies)

    def _serve(self) -> None:
        self._httpd.serve_forever(poll_interval=0.02)

    def start(self) -> FakeOpenAIServer:
        """Start serving in the background."""
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop serving; requests still sleeping in a delay are abandoned."""
        self._stop.set()
        self._httpd.shutdown()
        self._httpd.server_close()

    def __enter__(self) -> FakeOpenAIServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def answer(self, request: RecordedRequest) -> FakeReply:
        """Record ``request`` and choose its reply (queue first, then the responder)."""
        if request.method == "GET":
            with self._lock:
                self.requests.append(request)
            models = [{"id": m, "object": "model", "owned_by": "fake"} for m in FAKE_MODELS]
            return FakeReply(200, {"object": "list", "data": models})
        with self._lock:
            self.requests.append(request)
            queued = self._queue.popleft() if self._queue else None
        return queued or self.responder(request.body or {})

    def wait(self, seconds: float) -> None:
        """Sleep ``seconds`` unless the server is closed first."""
        self._stop.wait(seconds)


def _make_handler(server: FakeOpenAIServer) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def do_GET(self) -> None:
            if self.path.rstrip("/").endswith("/models"):
                self._serve(None)
            else:
                self._send(FakeReply(404, {"error": {"message": f"no route {self.path}"}}))

        def do_POST(self) -> None:
            length = int(self.headers.get("Content-Length") or 0)
            raw = self.rfile.read(length)
            if not self.path.rstrip("/").endswith("/chat/completions"):
                self._send(FakeReply(404, {"error": {"message": f"no route {self.path}"}}))
                return
            try:
                body = json.loads(raw or b"{}")
            except json.JSONDecodeError:
                self._send(FakeReply(400, {"error": {"message": "body is not JSON"}}))
                return
            self._serve(body)

        def _serve(self, body: dict[str, Any] | None) -> None:
            headers = {k.lower(): v for k, v in self.headers.items()}
            try:
                reply = server.answer(RecordedRequest(self.command, self.path, headers, body))
            except Exception as exc:  # a responder's bug: a 500 that says so, as servers do
                traceback.print_exc()
                reply = error(500, f"the fake server failed: {type(exc).__name__}: {exc}")
            if reply.delay_s > 0:
                server.wait(reply.delay_s)
            self._send(reply)

        def _send(self, reply: FakeReply) -> None:
            if reply.hang_up:
                self.close_connection = True
                return
            is_json = isinstance(reply.body, dict)
            data = (json.dumps(reply.body) if is_json else str(reply.body)).encode()
            try:
                self.send_response(reply.status)
                self.send_header("Content-Type", "application/json" if is_json else "text/plain")
                self.send_header("Content-Length", str(len(data)))
                for key, value in reply.headers.items():
                    self.send_header(key, value)
                self.end_headers()
                self.wfile.write(data)
            except (BrokenPipeError, ConnectionResetError):
                pass  # the client gave up (a timeout test)

        def log_message(self, format: str, *args: Any) -> None:
            pass

    return Handler


def serve(argv: Iterable[str] | None = None) -> None:
    """Command line: serve a mode on a port until Ctrl-C."""
    parser = argparse.ArgumentParser(description="A FAKE OpenAI-compatible server for tests.")
    parser.add_argument("--port", type=int, default=8765)
    parser.add_argument("--mode", choices=sorted(RESPONDERS), default="echo")
    args = parser.parse_args(list(argv) if argv is not None else None)
    with FakeOpenAIServer(RESPONDERS[args.mode](), port=args.port) as fake:
        print(f"fake OpenAI server ({args.mode}) at {fake.base_url}; Ctrl-C stops it", flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass


if __name__ == "__main__":
    serve()
