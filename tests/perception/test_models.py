"""Grounding DINO and SAM over transformers: the pure post-processing, and the whole path
on TINY RANDOMLY INITIALISED models (stand-ins: plumbing only, not detection quality)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from demoforge.perception.errors import PerceptionError
from demoforge.perception.frames import RGBDEpisode
from demoforge.perception.masks import DetectAndSegment
from demoforge.perception.models.grounding_dino import (
    caption,
    detections_from_outputs,
    prompt_words,
    token_spans,
)
from demoforge.perception.pipeline import perceive_episode
from demoforge.perception.registration.register import RegistrationConfig
from demoforge.perception.sim.blocks import RenderedEpisode
from demoforge.perception.track import PoseEstimate, PoseFailure, TrackerConfig


def test_the_caption_closes_each_prompt_and_spans_skip_the_full_stops() -> None:
    assert caption(["Green  Block", "blue block."]) == "green block . blue block ."
    # [CLS] green block . blue block . [SEP]
    assert token_spans([2, 2]) == [(1, 3), (4, 6)]
    with pytest.raises(PerceptionError, match="needs a word"):
        prompt_words(" . ")


def test_each_box_takes_the_prompt_its_tokens_score_highest() -> None:
    probabilities = np.zeros((3, 8))
    probabilities[0, 2] = 0.9  # query 0: "green block"
    probabilities[1, 5] = 0.6  # query 1: "blue block"
    probabilities[2, 1] = 0.1  # query 2: below the threshold
    boxes = np.array([[0.5, 0.5, 0.2, 0.4], [0.1, 0.1, 0.4, 0.4], [0.5, 0.5, 1.0, 1.0]])
    found = detections_from_outputs(
        probabilities, boxes, [(1, 3), (4, 6)], ["green block", "blue block"], (100, 200), 0.35
    )
    assert [(d.prompt, round(d.score, 2)) for d in found] == [
        ("green block", 0.9),
        ("blue block", 0.6),
    ]
    np.testing.assert_allclose(found[0].box, [80.0, 30.0, 120.0, 70.0])
    np.testing.assert_allclose(found[1].box, [0.0, 0.0, 60.0, 30.0])  # clipped to the image


def test_a_missing_model_folder_is_one_clear_error(tmp_path: Path) -> None:
    pytest.importorskip("transformers")
    from demoforge.perception.models.grounding_dino import GroundingDinoDetector
    from demoforge.perception.models.sam import SamSegmenter

    with pytest.raises(PerceptionError, match="cannot load Grounding DINO from"):
        GroundingDinoDetector.load(str(tmp_path / "nothing"))
    with pytest.raises(PerceptionError, match="cannot load SAM from"):
        SamSegmenter.load(str(tmp_path / "nothing"))


def test_tiny_random_models_run_the_pipeline_end_to_end(
    mug_episode: RenderedEpisode, tiny_model_dirs: tuple[Path, Path]
) -> None:
    """RGB-D frames -> tiny detector -> tiny segmenter -> clouds -> tracking (PLUMBING ONLY)."""
    from demoforge.perception.models.grounding_dino import GroundingDinoDetector
    from demoforge.perception.models.sam import SamSegmenter

    detector_dir, segmenter_dir = tiny_model_dirs
    detector = GroundingDinoDetector.load(str(detector_dir), box_threshold=0.0)
    segmenter = SamSegmenter.load(str(segmenter_dir))
    frames = mug_episode.episode.frames[:3]
    episode = RGBDEpisode(mug_episode.episode.cameras, frames, "cam0")
    rgb = frames[0].images["cam0"].rgb
    detections = detector.detect(rgb, ["mug", "green block"])
    assert detections and {d.prompt for d in detections} <= {"mug", "green block"}
    assert all(0 <= d.score <= 1 and d.box.shape == (4,) for d in detections)
    masks = segmenter.segment(rgb, np.stack([d.box for d in detections[:2]]))
    assert masks.shape == (2, *rgb.shape[:2]) and masks.dtype == bool
    coarse = RegistrationConfig(voxel_size=0.01, global_voxel_size=0.02, ransac_iterations=100)
    result = perceive_episode(
        episode,
        ["mug", "green block", "red mug"],  # "red" is not in the tiny vocabulary: [UNK]
        DetectAndSegment(detector, segmenter),
        TrackerConfig(registration=coarse),
        np.random.default_rng(0),
    )
    for name in result.objects:
        rows = result.results[name]
        assert len(rows) == 3
        assert all(isinstance(r, PoseEstimate | PoseFailure) and r.object == name for r in rows)
    assert any(isinstance(r, PoseEstimate) for name in result.objects for r in result.results[name])
