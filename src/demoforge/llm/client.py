"""The chat client: structured replies from any OpenAI-compatible server, cached and costed.

:meth:`LLMClient.complete` sends a conversation, asks for a reply matching a pydantic
schema, and returns it parsed (:class:`Reply`). Structured output is requested as a
``json_schema`` response format; a server that rejects it gets ``json_object`` with the
schema in the system message, and one that rejects that too gets plain text with the same
instruction (the client remembers the step it reached). The openai SDK is imported only
when a client is built, with its own retries off: this client retries 429, 5xx, timeouts
and connection errors itself, with logged, capped exponential backoff.

A client keeps running totals in :attr:`LLMClient.usage`; it is not meant to be shared
between threads (give each worker its own, from the same picklable :class:`LLMConfig`).
"""

from __future__ import annotations

import json
import logging
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np
from pydantic import BaseModel

from demoforge.llm.cache import CachedReply, CacheKey, ResponseCache
from demoforge.llm.config import (
    API_KEY_ENV_VARS,
    LOCAL_PLACEHOLDER_KEY,
    LLMConfig,
    api_key_from_env,
)
from demoforge.llm.cost import estimate_cost
from demoforge.llm.errors import (
    LLMAuthError,
    LLMError,
    LLMMessageError,
    LLMModelNotFound,
    LLMRequestError,
    LLMResponseError,
    LLMUnavailable,
)
from demoforge.llm.messages import ChatMessage, messages_hash, to_openai
from demoforge.llm.parsing import parse_reply
from demoforge.llm.request import MODES, Completion, build_request, make_sdk, read_completion
from demoforge.llm.retry import Failure, FailureKind, backoff_delay, classify
from demoforge.llm.usage import CallUsage, UsageTotals
from demoforge.text import counted

T = TypeVar("T", bound=BaseModel)
log = logging.getLogger(__name__)

_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


@dataclass(frozen=True)
class Reply(Generic[T]):
    """A validated reply: the parsed object, the text it came from, and what it cost."""

    parsed: T
    raw_text: str
    usage: CallUsage
    cached: bool
    key: CacheKey | None = None  # where the cache keeps it (see LLMClient.discard)


class LLMClient:
    """Talks to one model at one endpoint; see the module docstring.

    ``sleep`` (default :func:`time.sleep`) waits between retries and ``rng`` draws the
    backoff jitter (default: fresh entropy, so parallel workers do not retry in step).
    """

    def __init__(
        self,
        config: LLMConfig,
        *,
        sleep: Callable[[float], None] = time.sleep,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.config = config
        self.usage = UsageTotals()
        self._key = api_key_from_env(config)
        self._sdk = make_sdk(config, self._key)
        self._cache = ResponseCache(config.resolved_cache_dir()) if config.use_cache else None
        self._mode = 0
        self._schema_answered = False
        self._sleep = sleep
        self._rng = rng if rng is not None else np.random.default_rng()

    def __repr__(self) -> str:
        return f"LLMClient(model={self.config.model!r}, endpoint={self.config.endpoint!r})"

    @property
    def json_schema_supported(self) -> bool | None:
        """Whether the server took a ``json_schema`` response format; ``None``: not asked yet."""
        if self._mode > 0:
            return False
        return True if self._schema_answered else None

    def close(self) -> None:
        """Close the HTTP connections."""
        self._sdk.close()

    def __enter__(self) -> LLMClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def complete(
        self,
        messages: Sequence[ChatMessage],
        schema: type[T],
        *,
        name: str,
        seed: int | None = None,
    ) -> Reply[T]:
        """Ask for a reply matching ``schema`` (``name`` labels it, ``[A-Za-z0-9_-]{1,64}``).

        Raises :class:`LLMResponseError` for a reply that is not JSON or not valid,
        :class:`LLMUnavailable` when retries run out, :class:`LLMAuthError`,
        :class:`LLMModelNotFound` or :class:`LLMRequestError` at once otherwise.
        """
        if not _NAME.match(name):
            raise ValueError(f"schema name must match [A-Za-z0-9_-]{{1,64}}, got {name!r}")
        if not messages:
            raise LLMMessageError("a request needs at least one message")
        key = self._cache_key(messages, schema, name, seed)
        hit = self._from_cache(key, schema)
        if hit is not None:
            return hit
        start = time.perf_counter()
        try:
            completion = self._request(to_openai(messages), schema, name, seed)
            usage = self._usage_of(completion, time.perf_counter() - start)
            self.usage.add(usage)
            parsed = parse_reply(completion.text, schema, finish_reason=completion.finish_reason)
        except LLMResponseError as error:
            raise LLMResponseError(self._redact(str(error)), error.raw_text) from None
        text = completion.text or ""
        self._store(key, CachedReply(text, usage.prompt_tokens, usage.completion_tokens))
        log.debug("LLM %s: %s tokens in %.2f s", name, usage.prompt_tokens, usage.seconds)
        return Reply(parsed, text, usage, cached=False, key=key)

    def discard(self, reply: Reply[Any]) -> None:
        """Forget ``reply``: a caller found it unusable, so no rerun is served it again."""
        if self._cache is not None and reply.key is not None:
            self._cache.remove(reply.key)

    def _cache_key(
        self, messages: Sequence[ChatMessage], schema: type[BaseModel], name: str, seed: int | None
    ) -> CacheKey:
        return CacheKey(
            model=self.config.model,
            base_url=self.config.endpoint,
            messages_hash=messages_hash(messages),
            schema_name=name,
            schema_json=json.dumps(schema.model_json_schema(), sort_keys=True),
            temperature=self.config.temperature,
            seed=seed,
            max_tokens=self.config.max_tokens,
        )

    def _from_cache(self, key: CacheKey, schema: type[T]) -> Reply[T] | None:
        if self._cache is None:
            return None
        start = time.perf_counter()
        stored = self._cache.get(key)
        if stored is None:
            return None
        try:
            parsed = parse_reply(stored.raw_text, schema)
        except LLMResponseError as error:
            log.warning("ignoring a cached reply that no longer validates: %s", error)
            return None
        seconds = time.perf_counter() - start
        usage = CallUsage(stored.prompt_tokens, stored.completion_tokens, seconds, 0.0, True)
        self.usage.add(usage)
        return Reply(parsed, stored.raw_text, usage, cached=True, key=key)

    def _store(self, key: CacheKey, reply: CachedReply) -> None:
        if self._cache is None:
            return
        try:
            self._cache.put(key, reply)
        except OSError as error:  # the reply is paid for: hand it over anyway
            log.warning("could not write the LLM cache under %s: %s", self._cache.directory, error)

    def _usage_of(self, completion: Completion, seconds: float) -> CallUsage:
        prompt, output = completion.prompt_tokens, completion.completion_tokens
        if prompt is None or output is None:
            return CallUsage(prompt or 0, output or 0, seconds, None, False)
        cost = estimate_cost(self.config.model, prompt, output, self.config.prices)
        return CallUsage(prompt, output, seconds, cost, False)

    def _request(
        self, wire: list[dict[str, Any]], schema: type[BaseModel], name: str, seed: int | None
    ) -> Completion:
        retries = 0
        while True:
            try:
                request = build_request(self.config, MODES[self._mode], wire, schema, name, seed)
                response = self._sdk.chat.completions.create(**request)
            except Exception as error:
                failure = classify(error)
                if failure is None:
                    raise
                if self._fall_back(failure):
                    continue
                if failure.kind is not FailureKind.RETRY or retries >= self.config.max_retries:
                    raise self._error(failure, tries=retries + 1) from None
                self._wait(failure, retries)
                retries += 1
                continue
            if self._mode == 0:
                self._schema_answered = True
            return read_completion(response)

    def _fall_back(self, failure: Failure) -> bool:
        if failure.kind is not FailureKind.FORMAT_REJECTED or self._mode >= len(MODES) - 1:
            return False
        if self._schema_answered and failure.status != 400:
            return False  # it took json_schema before: this 422/501 is about something else
        old, self._mode = MODES[self._mode], self._mode + 1
        log.warning(
            "the LLM at %s rejected response_format %s (%s); using %s with the schema in the "
            "system message from now on",
            self.config.endpoint,
            old,
            self._redact(failure.reason),
            MODES[self._mode],
        )
        return True

    def _wait(self, failure: Failure, retry: int) -> None:
        delay = backoff_delay(
            retry,
            initial_s=self.config.backoff_s,
            max_s=self.config.backoff_max_s,
            rng=self._rng,
            retry_after=failure.retry_after_s,
        )
        log.warning(
            "LLM request to %s failed (%s); retry %d/%d in %.2f s",
            self.config.endpoint,
            self._redact(failure.reason),
            retry + 1,
            self.config.max_retries,
            delay,
        )
        self._sleep(delay)

    def _error(self, failure: Failure, *, tries: int) -> LLMError:
        where, reason = self.config.endpoint, self._redact(failure.reason)
        if failure.kind is FailureKind.AUTH:
            env = " or ".join(API_KEY_ENV_VARS)
            return LLMAuthError(f"the LLM at {where} refused the API key ({reason}); set {env}")
        if failure.kind is FailureKind.NOT_FOUND:
            return LLMModelNotFound(
                f"model {self.config.model!r} not found at {where} ({reason}); check the model "
                f"name ({where}/models lists what is served) and that --llm-base-url ends in /v1"
            )
        if failure.kind is FailureKind.RETRY:
            tried = counted(tries, "try", "tries")
            if failure.reached:  # an answer (an error) or a hang-up: the network is fine
                return LLMUnavailable(f"the LLM at {where} failed after {tried}: {reason}")
            if failure.status is None and "timed out" in reason:
                reason = f"timed out after {self.config.timeout_s:g} s"
            return LLMUnavailable(f"could not reach the LLM at {where} after {tried}: {reason}")
        return LLMRequestError(f"the LLM at {where} rejected the request ({reason})")

    def _redact(self, text: str) -> str:
        if len(self._key) < 8 or self._key == LOCAL_PLACEHOLDER_KEY:
            return text
        return text.replace(self._key, "[redacted]")
