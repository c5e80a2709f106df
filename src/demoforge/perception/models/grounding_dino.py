"""Open-vocabulary detection with Grounding DINO through transformers (paper §III-F).

:class:`GroundingDinoDetector` fills the :class:`~demoforge.perception.models.detect.Detector`
interface. The prompts go to the model as one caption, ``"green block. blue block."``; each
query box scores each prompt by the largest token probability inside that prompt's tokens
(:func:`token_spans`, :func:`detections_from_outputs`), takes its best prompt, and is kept
when that score reaches ``box_threshold``. Weights come from a model name on the Hugging
Face Hub (fetched once, cached by transformers) or a local folder written by
``save_pretrained``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.perception.deps import load_pretrained
from demoforge.perception.errors import PerceptionError
from demoforge.perception.models.detect import Detection

DEFAULT_DETECTOR = "IDEA-Research/grounding-dino-tiny"


def caption(prompts: Sequence[str]) -> str:
    """The caption Grounding DINO reads: lower-case prompts, each closed by ``" ."``."""
    return " ".join(f"{prompt_words(p)} ." for p in prompts)


def prompt_words(prompt: str) -> str:
    """A prompt as the model reads it: lower case, single spaces, no full stops."""
    words = " ".join(prompt.replace(".", " ").lower().split())
    if not words:
        raise PerceptionError(f"a detector prompt needs a word, got {prompt!r}")
    return words


def token_spans(token_counts: Sequence[int]) -> list[tuple[int, int]]:
    """``[start, end)`` token positions of each prompt in the tokenised caption.

    The caption tokenises as ``[CLS] prompt_0 . prompt_1 . ... [SEP]``; ``token_counts``
    are the prompts' own token counts.
    """
    spans, start = [], 1
    for count in token_counts:
        spans.append((start, start + count))
        start += count + 1
    return spans


def detections_from_outputs(
    probabilities: NDArray[np.float64],
    boxes_cxcywh: NDArray[np.float64],
    spans: Sequence[tuple[int, int]],
    prompts: Sequence[str],
    image_size: tuple[int, int],
    box_threshold: float,
) -> list[Detection]:
    """Detections from one image's outputs (see the module docstring).

    ``probabilities`` ``(Q, L)``: per query and token, in [0, 1]; ``boxes_cxcywh`` ``(Q, 4)``:
    centre and size relative to the image; ``image_size`` ``(H, W)`` [px].
    """
    per_prompt = np.stack([probabilities[:, a:b].max(axis=1) for a, b in spans], axis=1)
    best, score = per_prompt.argmax(axis=1), per_prompt.max(axis=1)
    height, width = image_size
    cx, cy, w, h = (boxes_cxcywh[:, i] for i in range(4))
    corners = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1)
    corners = np.clip(corners * [width, height, width, height], 0, [width, height, width, height])
    return [
        Detection(prompts[int(best[q])], corners[q].astype(np.float64), float(score[q]))
        for q in np.flatnonzero(score >= box_threshold)
    ]


class GroundingDinoDetector:
    """Grounding DINO behind :class:`~demoforge.perception.models.detect.Detector`.

    ``model`` is a ``GroundingDinoForObjectDetection``, ``processor`` its
    ``GroundingDinoProcessor``; :meth:`load` builds both from a name or a folder.
    """

    def __init__(
        self, model: Any, processor: Any, *, box_threshold: float = 0.35, device: str = "cpu"
    ) -> None:
        if not 0.0 <= box_threshold <= 1.0:
            raise PerceptionError(f"box_threshold must lie in [0, 1], got {box_threshold}")
        self.model = model.to(device).eval()
        self.processor = processor
        self.box_threshold = box_threshold
        self.device = device

    @classmethod
    def load(
        cls, name_or_path: str, *, box_threshold: float = 0.35, device: str = "cpu"
    ) -> GroundingDinoDetector:
        """The model and processor named ``name_or_path`` (Hub name or local folder)."""
        model, processor = load_pretrained(
            "GroundingDinoForObjectDetection",
            "GroundingDinoProcessor",
            name_or_path,
            "Grounding DINO",
            "config.json, the weights and the processor files",
        )
        return cls(model, processor, box_threshold=box_threshold, device=device)

    def detect(self, rgb: NDArray[np.uint8], prompts: Sequence[str]) -> list[Detection]:
        """Every box scoring at least ``box_threshold`` for one of ``prompts`` in ``rgb``."""
        import torch

        if not prompts:
            return []
        tokenizer = self.processor.tokenizer
        spans = token_spans([len(tokenizer.tokenize(prompt_words(p))) for p in prompts])
        limit = int(self.model.config.max_text_len)
        if spans[-1][1] + 1 > limit:
            raise PerceptionError(
                f"the prompts {list(prompts)} take {spans[-1][1] + 1} tokens; Grounding DINO "
                f"reads at most {limit}: name fewer objects or use shorter names"
            )
        inputs = self.processor(images=rgb, text=caption(prompts), return_tensors="pt")
        with torch.no_grad():
            outputs = self.model(**inputs.to(self.device))
        return detections_from_outputs(
            outputs.logits[0].sigmoid().double().cpu().numpy(),
            outputs.pred_boxes[0].double().cpu().numpy(),
            spans,
            prompts,
            rgb.shape[:2],
            self.box_threshold,
        )
