"""Words for messages: a count with its noun in the right number."""

from __future__ import annotations


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``"1 demo"``, ``"3 demos"``; ``plural`` for nouns that do not take an s (``"tries"``)."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"
