"""Words for messages: a count with its noun in the right number, a "did you mean"."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``"1 demo"``, ``"3 demos"``; ``plural`` for nouns that do not take an s (``"tries"``)."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"


def did_you_mean(name: str, known: Iterable[str], form: str = "; {}") -> str:
    """The hint "did you mean 'x'?" in ``form``, x the known name nearest ``name``; or ``""``."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return form.format(f"did you mean {close[0]!r}?") if close else ""
