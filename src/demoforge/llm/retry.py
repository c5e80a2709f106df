"""Which SDK failures are worth retrying, and how long to wait before the next try.

:func:`classify` maps an exception of the openai SDK to a :class:`Failure`: retry (429,
408, 409, 5xx except 501, timeouts, connection errors), auth (401/403), not-found (404),
format-rejected (the server does not support the requested ``response_format``: a 400
whose body names it, or 422/501), or a plain bad request (any other 4xx). The SDK is
imported here only when an exception is classified.
"""

from __future__ import annotations

import email.utils
import time
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum

import numpy as np


class FailureKind(StrEnum):
    """What to do about a failed attempt."""

    RETRY = "retry"
    AUTH = "auth"
    NOT_FOUND = "not_found"
    FORMAT_REJECTED = "format_rejected"
    REQUEST = "request"


@dataclass(frozen=True)
class Failure:
    """A classified failure: ``reason`` is one line of server or transport text.

    ``reached``: the server took the request (it answered with an error, or hung up on it),
    so the fault is not the network's.
    """

    kind: FailureKind
    reason: str
    status: int | None = None
    retry_after_s: float | None = None
    reached: bool = False


_FORMAT_WORDS = ("response_format", "json_schema", "json schema", "structured output")
_REASON_CHARS = 300


def server_message(body: object) -> str:
    """The human part of an error body (``{"message": ...}`` or text), on one short line."""
    if isinstance(body, Mapping):
        message = body.get("message") or body.get("detail") or body.get("error") or body
    else:
        message = body
    text = " ".join(str(message if message is not None else "").split())
    return text if len(text) <= _REASON_CHARS else text[:_REASON_CHARS] + "..."


def retry_after_s(headers: Mapping[str, str]) -> float | None:
    """The server's requested delay [s] from ``retry-after-ms`` or ``retry-after``, if any."""
    lowered = {k.lower(): v for k, v in headers.items()}
    try:
        if "retry-after-ms" in lowered:
            return max(0.0, float(lowered["retry-after-ms"]) / 1000.0)
        if "retry-after" in lowered:
            value = lowered["retry-after"]
            try:
                return max(0.0, float(value))
            except ValueError:
                when = email.utils.parsedate_to_datetime(value)
                return max(0.0, when.timestamp() - time.time())
    except (ValueError, TypeError, OverflowError):
        return None
    return None


def backoff_delay(
    retry: int,
    *,
    initial_s: float,
    max_s: float,
    rng: np.random.Generator,
    retry_after: float | None = None,
) -> float:
    """Delay [s] before retry number ``retry`` (0-based), at most ``max_s``.

    Exponential with "equal jitter": half of ``initial_s * 2**retry`` plus a uniform draw
    of up to the other half. A server's Retry-After wins when it is longer (still capped).
    """
    base = min(max_s, initial_s * 2.0**retry)
    delay = base / 2 + float(rng.uniform(0.0, base / 2)) if base > 0 else 0.0
    if retry_after is not None:
        delay = max(delay, retry_after)
    return min(max_s, delay)


def classify(error: Exception) -> Failure | None:
    """The :class:`Failure` an openai SDK exception stands for; ``None`` if not the SDK's."""
    import openai

    if isinstance(error, openai.APITimeoutError):
        return Failure(FailureKind.RETRY, "the request timed out")
    if isinstance(error, openai.APIConnectionError):
        return _connection_failure(error)
    if not isinstance(error, openai.APIStatusError):
        return None
    status = error.status_code
    message = server_message(error.body)
    reason = f"HTTP {status}: {message}" if message else f"HTTP {status}"
    if status in (401, 403):
        return Failure(FailureKind.AUTH, reason, status, reached=True)
    if status == 404:
        return Failure(FailureKind.NOT_FOUND, reason, status, reached=True)
    if status in (422, 501) or (status == 400 and _mentions_format(str(error.body))):
        return Failure(FailureKind.FORMAT_REJECTED, reason, status, reached=True)
    if status in (408, 409, 429) or status >= 500:
        wait = retry_after_s(dict(error.response.headers.items()))
        return Failure(FailureKind.RETRY, reason, status, wait, reached=True)
    return Failure(FailureKind.REQUEST, reason, status, reached=True)


def _connection_failure(error: Exception) -> Failure:
    """A transport failure: no connection, or a server that hung up without answering."""
    cause = error.__cause__ or error.__context__
    # httpx's RemoteProtocolError, by name: the SDK's transport is httpx or (openai 3) httpx2
    if type(cause).__name__ == "RemoteProtocolError":  # it read the request, then hung up
        reason = "it closed the connection without answering (the server's log may say why)"
        return Failure(FailureKind.RETRY, reason, reached=True)
    detail = server_message(str(cause)) if cause is not None else str(error)
    return Failure(FailureKind.RETRY, f"connection failed ({detail})")


def _mentions_format(message: str) -> bool:
    lowered = message.lower()
    return any(word in lowered for word in _FORMAT_WORDS)
