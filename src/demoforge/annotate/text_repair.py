"""The repair of F's text: wrongly recalled poses rewritten as the recorded ones (§III-B).

The paper replaces a key pose the LLM listed wrongly by the recorded pose "both in the
extracted list of key poses and the text of the demo description". The list is rebuilt from
the recording in :mod:`demoforge.annotate.llm_repair`; this module mends the text G reads
(the description and each rule's text). Wherever it writes a wrong triple (a position in mm
or Euler angles in degrees) as three numbers joined by commas, each optionally labelled
(``(512, -30, 120)``, ``[512.0, -30.5, 120.0]``, ``x=512, y=-30, z=120``,
``"x": 512, "y": -30, "z": 120``, or three of a trajectory row's six), the recorded triple is
written in its place, at the precision each number was written with. A written number
stands for a listed value when it is that value rounded to the written decimals.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

_NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?")
_SEPARATOR = re.compile(r"\s*,\s*(?:[\"']?[xyz][\"']?\s*[:=]\s*)?", re.IGNORECASE)

Triple = tuple[float, float, float]


@dataclass(frozen=True)
class Recall:
    """A triple the LLM listed (``listed``) in place of the recorded one (same units)."""

    listed: Triple
    recorded: Triple


def _decimals(number: str) -> int:
    return len(number.partition(".")[2])


def _stands_for(written: Sequence[re.Match[str]], values: Triple) -> bool:
    return all(
        abs(float(m.group()) - v) <= 0.5 * 10.0 ** -_decimals(m.group()) + 1e-9
        for m, v in zip(written, values, strict=True)
    )


def _written(value: float, decimals: int) -> str:
    return f"{round(value, decimals) + 0.0:.{decimals}f}"  # + 0.0: no "-0"


def _recall_at(
    numbers: Sequence[re.Match[str]], text: str, recalls: Sequence[Recall]
) -> Recall | None:
    """The recall whose listed triple ``numbers`` (three, in a row) write, if they are joined."""
    if not all(_SEPARATOR.fullmatch(text, a.end(), b.start()) for a, b in pairwise(numbers)):
        return None
    return next((r for r in recalls if _stands_for(numbers, r.listed)), None)


def correct_recalls(text: str, recalls: Sequence[Recall]) -> str:
    """``text`` with every written triple of a ``listed`` value replaced by its ``recorded``."""
    numbers = list(_NUMBER.finditer(text))
    parts, cursor, i = [], 0, 0
    while i + 3 <= len(numbers):
        window = numbers[i : i + 3]
        recall = _recall_at(window, text, recalls)
        if recall is None:
            i += 1
            continue
        for match, value in zip(window, recall.recorded, strict=True):
            parts += [text[cursor : match.start()], _written(value, _decimals(match.group()))]
            cursor = match.end()
        i += 3  # a number belongs to one triple at most
    return "".join([*parts, text[cursor:]])
