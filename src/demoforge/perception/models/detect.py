"""The two model interfaces of perception: an open-vocabulary detector, a box-prompted segmenter.

Any model fills them through these two methods; Grounding DINO
(:mod:`~demoforge.perception.models.grounding_dino`) and SAM
(:mod:`~demoforge.perception.models.sam`) over transformers do.

Boxes are ``(x0, y0, x1, y1)`` in pixels of the image they were found in.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True, eq=False)
class Detection:
    """One box: the prompt it answers, the box ``(4,)`` [px] and the score in [0, 1].

    ``prompt`` is one of the prompts the detector was given.
    """

    prompt: str
    box: NDArray[np.float64]
    score: float


class Detector(Protocol):
    """Finds objects named by text prompts in an RGB image."""

    def detect(self, rgb: NDArray[np.uint8], prompts: Sequence[str]) -> list[Detection]:
        """Every box found for any of ``prompts`` in ``rgb`` (H, W, 3); each names its prompt."""
        ...


class Segmenter(Protocol):
    """Masks the object inside each box of an RGB image."""

    def segment(self, rgb: NDArray[np.uint8], boxes: NDArray[np.float64]) -> NDArray[np.bool_]:
        """One (H, W) mask per box: ``(n, H, W)`` bool for ``boxes`` ``(n, 4)`` [px]."""
        ...


def best_per_prompt(
    detections: Sequence[Detection], prompts: Sequence[str]
) -> dict[str, Detection]:
    """The highest-scoring detection of each prompt that has one (prompts in input order)."""
    best: dict[str, Detection] = {}
    for detection in detections:
        held = best.get(detection.prompt)
        if held is None or detection.score > held.score:
            best[detection.prompt] = detection
    return {prompt: best[prompt] for prompt in prompts if prompt in best}
