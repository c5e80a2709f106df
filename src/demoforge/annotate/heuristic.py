"""The heuristic annotator: key poses from gripper events and pauses, no LLM.

This is the non-LLM stand-in for F and the baseline it is compared with. Key frames are

- the first and the last step;
- every gripper event: a step whose gripper *command* (``demo.actions[:, 7]``, closed iff
  > 0) differs from the previous step's;
- with ``include_pauses``, every pause: a run of at least ``min_pause_steps`` steps whose
  EE speed (from ``demo.eef_poses``) is below ``pause_speed``; the frame is the step of
  least speed in the run.

Interior frames may be shifted by up to ``jitter`` steps (drawn from the rng), then frames
closer than ``merge_within`` steps merge (endpoints win over gripper events, which win
over pauses). Each key pose is the recorded EE pose at its step and is tied to the object
nearest the gripper among those still within ``anchor_tolerance`` of their step-0 position
(a carried or already placed object is no reliable anchor; an object that drifts on its own,
like a walking block, gets its drift on top): rule ``follow_object``, or
``fixed_world`` when none qualifies. The first key pose gets ``start_pose``.

With ``held_anchor="grasp_site"``, a frame where the hand is at an object it has moved, with
no unmoved object beside that one (a drawer's handle pulled out, not a block set down on
another), takes the unmoved object nearest where the hand last closed instead: the end of a
drawer's pull belongs to the cabinet the handle was on, however near the mug lies. Which
choice a task needs, the bandit finds: the variants draw it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Literal, get_args

import numpy as np

from demoforge.annotate.base import Annotator, SourceRef
from demoforge.annotate.keyframes import (
    FrameReason,
    KeyFrame,
    ee_speeds,
    gripper_events,
    jitter_frames,
    last_grasp,
    merge_key_frames,
    moved_object_at_hand,
    nearest_anchor,
    pause_frames,
)
from demoforge.core.annotation import (
    AdaptationKind,
    AdaptationRule,
    Annotation,
    KeyPose,
    Provenance,
)
from demoforge.core.demo import Demo
from demoforge.envs.registry import task_spec

if TYPE_CHECKING:
    from demoforge.annotate.registry import AnnotatorContext


HeldAnchor = Literal["hand", "grasp_site"]
"""Where a frame at an object the robot has moved, alone, looks for its anchor: nearest the
hand, or nearest where the hand last closed (see the module doc)."""
HELD_ANCHORS: tuple[HeldAnchor, ...] = get_args(HeldAnchor)


@dataclass(frozen=True)
class HeuristicConfig:
    """Options of the heuristic annotator.

    ``pause_speed`` [m/s], ``min_pause_steps``, ``jitter`` and ``merge_within`` [steps],
    ``control_dt`` [s] (time between demo steps; ``None``: the demo's task's
    ``control_period``) and
    ``anchor_tolerance`` [m] (an object moved this far from its step-0 position is no anchor),
    ``held_anchor``: where a frame at a moved object, alone, looks for its anchor (one of
    :data:`HELD_ANCHORS`; see the module doc).
    """

    pause_speed: float = 0.05
    min_pause_steps: int = 2
    include_pauses: bool = True
    jitter: int = 0
    merge_within: int = 3
    control_dt: float | None = None
    anchor_tolerance: float = 0.01
    held_anchor: HeldAnchor = "hand"

    def __post_init__(self) -> None:
        if self.held_anchor not in HELD_ANCHORS:
            raise ValueError(
                f"HeuristicConfig.held_anchor must be one of {', '.join(HELD_ANCHORS)}, "
                f"got {self.held_anchor!r}"
            )
        for name in ("pause_speed", "control_dt", "anchor_tolerance"):
            value = getattr(self, name)
            if name == "control_dt" and value is None:
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"HeuristicConfig.{name} must be positive, got {value!r}")
        for name, low in (("min_pause_steps", 1), ("jitter", 0), ("merge_within", 1)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ValueError(f"HeuristicConfig.{name} must be an int >= {low}, got {value!r}")
        if not isinstance(self.include_pauses, bool):
            raise ValueError(
                f"HeuristicConfig.include_pauses must be a bool, got {self.include_pauses!r}"
            )


def heuristic_variants(rng: np.random.Generator, n: int) -> list[HeuristicConfig]:
    """``n`` configs with options drawn from ``rng`` (candidate arms for the bandit)."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    return [
        HeuristicConfig(
            pause_speed=float(rng.uniform(0.02, 0.1)),
            min_pause_steps=int(rng.integers(1, 4)),
            include_pauses=bool(rng.random() < 0.8),
            jitter=int(rng.integers(0, 4)),
            merge_within=int(rng.integers(2, 7)),
            held_anchor=HELD_ANCHORS[int(rng.integers(len(HELD_ANCHORS)))],
        )
        for _ in range(n)
    ]


def find_key_frames(
    demo: Demo, config: HeuristicConfig, rng: np.random.Generator
) -> list[KeyFrame]:
    """The key frames of ``demo`` under ``config`` (see the module docstring)."""
    frames = gripper_events(demo.actions[:, 7])
    if config.include_pauses:
        dt = config.control_dt or task_spec(demo.scene.task).control_period
        speeds = ee_speeds(demo.eef_poses[:, :3], dt)
        frames += pause_frames(speeds, config.pause_speed, config.min_pause_steps)
    frames = jitter_frames(frames, len(demo), config.jitter, rng)
    return merge_key_frames(frames, len(demo), config.merge_within)


def _anchor(demo: Demo, t: int, config: HeuristicConfig) -> str | None:
    tolerance = config.anchor_tolerance
    if config.held_anchor == "grasp_site" and moved_object_at_hand(demo, t, tolerance):
        grasp = last_grasp(demo.actions[:, 7], t)
        if grasp is not None:
            return nearest_anchor(demo, t, tolerance, demo.eef_poses[grasp, :3])
    return nearest_anchor(demo, t, tolerance)


def _key_pose(demo: Demo, frame: KeyFrame, config: HeuristicConfig) -> KeyPose:
    t = frame.timestep
    pose, gripper = demo.eef_poses[t], float(np.clip(demo.actions[t, 7], -1.0, 1.0))
    if frame.reason is FrameReason.START:
        rule = AdaptationRule(
            kind=AdaptationKind.START_POSE, text="start at the new scene's initial EE pose"
        )
        return KeyPose(timestep=t, pose=tuple(pose), gripper=gripper, rule=rule)
    anchor = _anchor(demo, t, config)
    if anchor is None:
        rule = AdaptationRule(kind=AdaptationKind.FIXED_WORLD, text="keep this world pose")
        return KeyPose(timestep=t, pose=tuple(pose), gripper=gripper, rule=rule)
    rule = AdaptationRule(
        kind=AdaptationKind.FOLLOW_OBJECT, object=anchor, text=f"keep the pose relative to {anchor}"
    )
    return KeyPose(timestep=t, pose=tuple(pose), gripper=gripper, objects=(anchor,), rule=rule)


def describe(key_poses: list[KeyPose], frames: list[KeyFrame], task: str) -> str:
    """Plain-text summary, one line per key pose.

    E.g. ``"key pose 2 (t=41): gripper closes near blue_block; follows blue_block"``.
    """
    lines = [f"Heuristic annotation of a {task!r} demo: {len(key_poses)} key poses."]
    for i, (key, frame) in enumerate(zip(key_poses, frames, strict=True)):
        event = frame.reason.value
        if frame.shift:
            event += f" (jittered {frame.shift:+d} steps)"
        rule = key.rule
        if rule.kind is AdaptationKind.START_POSE:
            lines.append(f"key pose {i} (t={key.timestep}): {event}; moves to the new start pose")
        elif rule.kind is AdaptationKind.FOLLOW_OBJECT:
            lines.append(
                f"key pose {i} (t={key.timestep}): {event} near {rule.object}; "
                f"follows {rule.object}"
            )
        else:
            lines.append(f"key pose {i} (t={key.timestep}): {event}; stays fixed in the world")
    return "\n".join(lines)


def _utc_now() -> datetime:
    return datetime.now(UTC)


class HeuristicAnnotator(Annotator):
    """The non-LLM stand-in for the annotator F, and the baseline it is compared with.

    ``now`` gives the ``created_at`` time stamp (inject a fixed clock for reproducible ids).
    """

    name = "heuristic"

    def __init__(
        self, config: HeuristicConfig | None = None, *, now: Callable[[], datetime] = _utc_now
    ) -> None:
        self.config = config or HeuristicConfig()
        self._now = now

    def annotate(self, demo: Demo, source: SourceRef, rng: np.random.Generator) -> Annotation:
        """Key poses of ``demo`` at its gripper events, pauses and endpoints."""
        frames = find_key_frames(demo, self.config, rng)
        key_poses = [_key_pose(demo, f, self.config) for f in frames]
        provenance = Provenance(
            annotator=self.name,
            source_file=source.file,
            source_demo=source.index,
            options=dataclasses.asdict(self.config),
            created_at=self._now().isoformat(),
        )
        return Annotation.build(
            task=demo.task,
            num_steps=len(demo),
            key_poses=key_poses,
            description=describe(key_poses, frames, demo.task),
            provenance=provenance,
        )


def heuristic_annotator(context: AnnotatorContext, rng: np.random.Generator) -> HeuristicAnnotator:
    """The registry's factory: a heuristic annotator with options drawn from ``rng``."""
    return HeuristicAnnotator(heuristic_variants(rng, 1)[0])
