"""Box-prompted segmentation with SAM through transformers (paper §III-F).

:class:`SamSegmenter` fills the :class:`~demoforge.perception.models.detect.Segmenter` interface:
each box prompts one mask (SAM's single-mask output), upsampled to the image and cut at
``mask_threshold`` on the mask logits. Weights come from a model name on the Hugging Face
Hub or a local folder written by ``save_pretrained``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.perception.deps import load_pretrained

DEFAULT_SEGMENTER = "facebook/sam-vit-base"


class SamSegmenter:
    """SAM behind :class:`~demoforge.perception.models.detect.Segmenter`.

    ``model`` is a ``SamModel``, ``processor`` its ``SamProcessor``; :meth:`load` builds both.
    """

    def __init__(
        self, model: Any, processor: Any, *, mask_threshold: float = 0.0, device: str = "cpu"
    ) -> None:
        self.model = model.to(device).eval()
        self.processor = processor
        self.mask_threshold = mask_threshold
        self.device = device

    @classmethod
    def load(
        cls, name_or_path: str, *, mask_threshold: float = 0.0, device: str = "cpu"
    ) -> SamSegmenter:
        """The model and processor named ``name_or_path`` (Hub name or local folder)."""
        model, processor = load_pretrained(
            "SamModel",
            "SamProcessor",
            name_or_path,
            "SAM",
            "config.json, the weights and preprocessor_config.json",
        )
        return cls(model, processor, mask_threshold=mask_threshold, device=device)

    def segment(self, rgb: NDArray[np.uint8], boxes: NDArray[np.float64]) -> NDArray[np.bool_]:
        """One mask per box: ``(n, H, W)`` bool for ``boxes`` ``(n, 4)`` [px]."""
        import torch

        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        if len(boxes) == 0:
            return np.zeros((0, *rgb.shape[:2]), dtype=bool)
        inputs = self.processor(images=rgb, input_boxes=[boxes.tolist()], return_tensors="pt")
        with torch.no_grad():
            outputs = self.model(
                pixel_values=inputs["pixel_values"].to(self.device),
                input_boxes=inputs["input_boxes"].to(self.device),
                multimask_output=False,
            )
        masks = self.processor.image_processor.post_process_masks(
            outputs.pred_masks.cpu(),
            inputs["original_sizes"],
            inputs["reshaped_input_sizes"],
            mask_threshold=self.mask_threshold,
        )[0]  # (n, 1, H, W)
        return np.asarray(masks[:, 0].numpy(), dtype=bool)
