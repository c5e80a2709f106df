"""How to reach an LLM: :class:`LLMConfig` (no secrets in it) and the API key from the env.

The same config works for OpenAI (``base_url=None``) and for a local OpenAI-compatible
server: vLLM (``http://127.0.0.1:8000/v1``), Ollama (``http://127.0.0.1:11434/v1``) or
llama.cpp's ``llama-server`` (``http://127.0.0.1:8080/v1``).
"""

from __future__ import annotations

import ipaddress
import os
from pathlib import Path
from urllib.parse import urlsplit

from pydantic import BaseModel, ConfigDict, Field, field_validator

from demoforge.llm.cost import ModelPrice
from demoforge.llm.errors import LLMAuthError

OPENAI_BASE_URL = "https://api.openai.com/v1"
API_KEY_ENV_VARS = ("DEMOFORGE_LLM_API_KEY", "OPENAI_API_KEY")
LOCAL_PLACEHOLDER_KEY = "not-needed"


class LLMConfig(BaseModel):
    """Which model, where, and how patiently to ask it (frozen, picklable, YAML-fillable).

    The API key is deliberately *not* a field: it is read from the environment when a
    client is built (:func:`api_key_from_env`), so a config can be logged, pickled to a
    worker or saved beside a run without leaking it.

    Fields: ``model`` the served model name; ``base_url`` the server's ``.../v1`` URL
    (``None``: OpenAI); ``timeout_s`` [s] per HTTP attempt; ``max_retries`` extra attempts
    after the first on 429, 5xx, timeouts and connection errors; ``backoff_s`` [s] the
    first retry delay, doubled each retry, with jitter, at most ``backoff_max_s`` [s]
    (which also caps a server's Retry-After); ``temperature`` (``None``: the server's
    default, needed for reasoning models such as o4-mini); ``max_tokens`` per reply
    (``None``: the server's default); ``cache_dir`` of the response cache (``None``:
    :meth:`resolved_cache_dir`); ``use_cache``: read and write that cache; ``prices``:
    USD per 1M tokens, overriding :data:`demoforge.llm.cost.PRICES`; ``credentials_over_http``:
    send the API key to a plain-``http://`` server that is not on this machine (refused
    otherwise: anyone on the way could read it).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    model: str = Field(default="gpt-4o", min_length=1)
    base_url: str | None = None
    timeout_s: float = Field(default=60.0, gt=0)
    max_retries: int = Field(default=4, ge=0, le=100)
    backoff_s: float = Field(default=1.0, ge=0)
    backoff_max_s: float = Field(default=30.0, ge=0)
    temperature: float | None = Field(default=0.7, ge=0, le=2)
    max_tokens: int | None = Field(default=None, ge=1)
    cache_dir: Path | None = None
    use_cache: bool = True
    prices: dict[str, ModelPrice] = Field(default_factory=dict)
    credentials_over_http: bool = False

    @field_validator("base_url")
    @classmethod
    def _check_base_url(cls, value: str | None) -> str | None:
        if value is None:
            return None
        if not value.startswith(("http://", "https://")):
            raise ValueError(
                f"base_url must start with http:// or https://, got {value!r} "
                "(e.g. http://127.0.0.1:8000/v1 for vLLM)"
            )
        return value.rstrip("/")

    @property
    def endpoint(self) -> str:
        """The base URL actually used: ``base_url``, or OpenAI's."""
        return self.base_url or OPENAI_BASE_URL

    def resolved_cache_dir(self) -> Path:
        """``cache_dir``, else ``$XDG_CACHE_HOME/demoforge/llm``, else ``~/.cache/...``."""
        if self.cache_dir is not None:
            return Path(self.cache_dir).expanduser()
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = Path(xdg) if xdg else Path.home() / ".cache"
        return root / "demoforge" / "llm"


def api_key_from_env(config: LLMConfig) -> str:
    """The API key: ``DEMOFORGE_LLM_API_KEY``, else ``OPENAI_API_KEY``.

    With neither set, a local server (``base_url`` given) gets the placeholder
    ``"not-needed"`` (most ignore the header); OpenAI's own URL raises
    :class:`~demoforge.llm.errors.LLMAuthError`.
    """
    for name in API_KEY_ENV_VARS:
        value = os.environ.get(name, "").strip()
        if value:
            _check_key_transport(config, name)
            return value
    if config.base_url is not None:
        return LOCAL_PLACEHOLDER_KEY
    raise LLMAuthError(
        f"no API key for {config.endpoint}: set {API_KEY_ENV_VARS[0]} or "
        f"{API_KEY_ENV_VARS[1]}, or point --llm-base-url at a local server that needs none"
    )


def _check_key_transport(config: LLMConfig, variable: str) -> None:
    """Refuse to send a key in clear text to another machine unless ``credentials_over_http``."""
    url = urlsplit(config.endpoint)
    if url.scheme != "http" or config.credentials_over_http or _is_loopback(url.hostname or ""):
        return
    raise LLMAuthError(
        f"refusing to send {variable} in clear text to {url.hostname} over plain http: use "
        "https, a server on this machine (127.0.0.1), unset the key if the server needs none, "
        "or pass --llm-key-over-http"
    )


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:  # a name: only "localhost" is known to stay on this machine
        return False
