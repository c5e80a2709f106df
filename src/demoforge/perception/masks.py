"""Where object masks come from: the ``ObjectMasker`` interface and its two implementations.

- :class:`DetectAndSegment`: an open-vocabulary detector boxes each named object, a
  promptable segmenter masks each box (paper §III-F: Grounding DINO, then SAM); any
  :class:`~demoforge.perception.models.detect.Detector` and
  :class:`~demoforge.perception.models.detect.Segmenter` fit.
- :class:`RecordedMasks`: masks stored with the frames (a simulator's segmentation). A
  stand-in for detection, for measuring the rest of the pipeline; never a command's default.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from demoforge.perception.errors import PerceptionError
from demoforge.perception.frames import RGBDFrame
from demoforge.perception.models.detect import Detector, Segmenter, best_per_prompt


class ObjectMasker(Protocol):
    """Masks of named objects in one camera's image of a frame.

    An implementation returns ``{object: (H, W) bool mask}`` for the objects it found; an
    object left out of the result was not detected in that image.
    """

    def masks(
        self, frame: RGBDFrame, camera: str, objects: Sequence[str]
    ) -> dict[str, NDArray[np.bool_]]:
        """The masks of ``objects`` in ``camera``'s image of ``frame``."""
        ...


class RecordedMasks:
    """The masks recorded with each frame (a STAND-IN for detection and segmentation)."""

    def masks(
        self, frame: RGBDFrame, camera: str, objects: Sequence[str]
    ) -> dict[str, NDArray[np.bool_]]:
        """The recorded masks of ``objects``; a frame without masks for ``camera`` is an error."""
        if camera not in frame.masks:
            raise PerceptionError(
                f"frame {frame.index} has no recorded masks for camera {camera!r}; recorded "
                f"masks stand in for the detector only where the episode has them"
            )
        recorded = frame.masks[camera]
        return {
            name: np.asarray(recorded[name], dtype=bool) for name in objects if name in recorded
        }


class DetectAndSegment:
    """Boxes from ``detector`` (the best box per object), masks from ``segmenter``."""

    def __init__(self, detector: Detector, segmenter: Segmenter) -> None:
        self.detector = detector
        self.segmenter = segmenter

    def masks(
        self, frame: RGBDFrame, camera: str, objects: Sequence[str]
    ) -> dict[str, NDArray[np.bool_]]:
        """Detect every object in the camera's RGB image, then segment each detection's box."""
        rgb = frame.images[camera].rgb
        best = best_per_prompt(self.detector.detect(rgb, objects), objects)
        if not best:
            return {}
        names = list(best)
        boxes = np.stack([best[name].box for name in names])
        masks = self.segmenter.segment(rgb, boxes)
        return {name: masks[i] for i, name in enumerate(names)}
