"""Words for messages: a count with its noun in the right number, a "did you mean", dollars."""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``"1 demo"``, ``"3 demos"``; ``plural`` for nouns that do not take an s (``"tries"``)."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"


def did_you_mean(name: str, known: Iterable[str], form: str = "; {}") -> str:
    """The hint "did you mean 'x'?" in ``form``, x the known name nearest ``name``; or ``""``."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return form.format(f"did you mean {close[0]!r}?") if close else ""


def usd(value: float) -> str:
    """Dollars to two significant digits, cents and up to the cent: ``$1.25``, ``$0.000014``."""
    if not math.isfinite(value):
        return "unknown"
    if value >= 0.01 or value == 0:
        return f"${value:,.2f}"
    digits = 1 - math.floor(math.log10(abs(value)))  # two significant digits
    return f"${value:.{digits}f}"
