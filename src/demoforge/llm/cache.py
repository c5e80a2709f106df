"""A content-addressed on-disk cache of LLM replies.

The key is a sha256 over everything that decides a reply: model, base URL, the hash of the
messages (images by their pixels), the schema's name and JSON schema, temperature, seed and
max_tokens. Each entry is one JSON file, ``<dir>/<key[:2]>/<key>.json``, written
atomically, holding the raw reply text and its token counts, never the API key. Only
replies that parsed and validated are stored (the client's job), so a bad reply is asked
for again rather than served again.

With ``seed=None`` a repeated call is still a hit: pass a different seed for each
independent sample you want (as the annotation loop does).
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from demoforge.data.atomic import write_text_atomic

log = logging.getLogger(__name__)

CACHE_FORMAT = 1


@dataclass(frozen=True)
class CacheKey:
    """What a reply depends on; :attr:`digest` names its cache file."""

    model: str
    base_url: str
    messages_hash: str
    schema_name: str
    schema_json: str
    temperature: float | None
    seed: int | None
    max_tokens: int | None

    @property
    def digest(self) -> str:
        """sha256 (hex) of the canonical JSON of all fields and the cache format."""
        fields = {"format": CACHE_FORMAT, **self.__dict__}
        return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class CachedReply:
    """A stored reply: its text and the token counts of the call that made it."""

    raw_text: str
    prompt_tokens: int
    completion_tokens: int


class ResponseCache:
    """Reply files under one directory (created on the first write)."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)

    def path(self, key: CacheKey) -> Path:
        """The file of ``key``."""
        digest = key.digest
        return self.directory / digest[:2] / f"{digest}.json"

    def get(self, key: CacheKey) -> CachedReply | None:
        """The stored reply for ``key``, or ``None`` (missing, unreadable or corrupt)."""
        path = self.path(key)
        try:
            entry: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
            return CachedReply(
                raw_text=str(entry["raw_text"]),
                prompt_tokens=int(entry["prompt_tokens"]),
                completion_tokens=int(entry["completion_tokens"]),
            )
        except FileNotFoundError:
            return None
        except (OSError, ValueError, KeyError, TypeError) as error:
            log.warning("ignoring unreadable LLM cache entry %s: %s", path, error)
            return None

    def remove(self, key: CacheKey) -> None:
        """Delete the entry of ``key``, if there is one (a failure to is logged, not raised)."""
        try:
            self.path(key).unlink(missing_ok=True)
        except OSError as error:
            log.warning("could not remove LLM cache entry %s: %s", self.path(key), error)

    def put(self, key: CacheKey, reply: CachedReply) -> Path:
        """Store ``reply`` under ``key`` atomically; returns the file written."""
        path = self.path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        entry = {
            "format": CACHE_FORMAT,
            "model": key.model,
            "base_url": key.base_url,
            "schema_name": key.schema_name,
            "temperature": key.temperature,
            "seed": key.seed,
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "raw_text": reply.raw_text,
            "prompt_tokens": reply.prompt_tokens,
            "completion_tokens": reply.completion_tokens,
        }
        write_text_atomic(path, json.dumps(entry, indent=1))
        return path
