"""Turn a reply's text into a validated pydantic object, or one clear :class:`LLMResponseError`.

Accepted: the text is a JSON object; or it contains a fenced block (```` ```json ... ``` ````)
holding one; or, failing both, the first ``{...}`` object that decodes, among the first
:data:`MAX_OBJECT_STARTS` braces. The object is then validated by the schema (pydantic's lax
mode, so ``"3"`` is a valid integer). A reply over :data:`MAX_REPLY_CHARS` characters, or
nested deeper than Python's parser goes, is refused before or while it is read: parsing time
stays linear in the reply's size.
"""

from __future__ import annotations

import itertools
import json
import re
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from demoforge.llm.errors import LLMResponseError

T = TypeVar("T", bound=BaseModel)

_FENCE = re.compile(r"```(?:json|JSON)?\s*\n?(.*?)```", re.DOTALL)
_SNIPPET = 80
MAX_REPLY_CHARS = 200_000  # our largest reply (query 2, 20 key poses) is about 10 000
MAX_OBJECT_STARTS = 32  # each try may read to the end of the text


def _snippet(text: str) -> str:
    flat = " ".join(text.split())
    return repr(flat if len(flat) <= _SNIPPET else flat[:_SNIPPET] + "...")


def extract_json(text: str) -> Any:
    """The JSON object in ``text`` (see the module docstring); raises LLMResponseError."""
    if len(text) > MAX_REPLY_CHARS:
        raise LLMResponseError(
            f"reply is {len(text)} characters long, over the {MAX_REPLY_CHARS} accepted: "
            f"{_snippet(text)}",
            raw_text=text[:MAX_REPLY_CHARS],
        )
    try:
        candidates = [text.strip(), *(m.strip() for m in _FENCE.findall(text))]
        for candidate in candidates:
            try:
                return json.loads(candidate)
            except json.JSONDecodeError:
                continue
        decoder = json.JSONDecoder()
        for match in itertools.islice(re.finditer(r"\{", text), MAX_OBJECT_STARTS):
            try:
                value, _ = decoder.raw_decode(text, match.start())
            except json.JSONDecodeError:
                continue
            return value
    except RecursionError:
        raise LLMResponseError(
            f"reply is JSON nested too deeply to read: {_snippet(text)}", raw_text=text
        ) from None
    raise LLMResponseError(f"reply is not JSON: {_snippet(text)}", raw_text=text)


def describe_validation_error(error: ValidationError, *, limit: int = 3) -> str:
    """A one-line summary of a pydantic error: ``loc: message; ...`` (first ``limit``)."""
    items = error.errors()
    parts = []
    for item in items[:limit]:
        loc = ".".join(str(p) for p in item["loc"]) or "(root)"
        parts.append(f"{loc}: {item['msg']}")
    more = f" (+{len(items) - limit} more)" if len(items) > limit else ""
    return "; ".join(parts) + more


def parse_reply(text: str | None, schema: type[T], *, finish_reason: str | None = None) -> T:
    """Parse and validate a reply's text against ``schema``; raises LLMResponseError."""
    truncated = " (reply was cut off: finish_reason=length; raise max_tokens)"
    note = truncated if finish_reason == "length" else ""
    if text is None or not text.strip():
        raise LLMResponseError(f"reply has no text (finish_reason={finish_reason}){note}", text)
    try:
        value = extract_json(text)
    except LLMResponseError as error:
        raise LLMResponseError(f"{error}{note}", text) from None
    if not isinstance(value, dict):
        kind = type(value).__name__
        raise LLMResponseError(f"reply is JSON but not an object ({kind}): {_snippet(text)}", text)
    try:
        return schema.model_validate(value)
    except ValidationError as error:
        summary = describe_validation_error(error)
        raise LLMResponseError(
            f"reply does not match {schema.__name__}: {summary}{note}", text
        ) from None
