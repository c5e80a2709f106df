"""Turning the LLM's annotation reply into key poses: the paper's repair and reject rules.

Repair (paper §III-B): a key pose whose listed pose differs from the recorded pose at its
timestep is replaced by the recorded one, in the list and in the text (the description and
the rules' texts, :mod:`demoforge.annotate.text_repair`); the first and last poses are added
if missing.
Reject (the whole annotation is made again): a timestep outside the demo, a rule naming
an object the demo does not have, or anything else that cannot be processed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from demoforge.annotate.text_repair import Recall, correct_recalls
from demoforge.core.annotation import AdaptationKind, AdaptationRule, AnnotationError, KeyPose
from demoforge.core.demo import Demo
from demoforge.core.pose import Pose
from demoforge.geometry.llm_units import LLMPose, llm_to_pose, pose_to_llm
from demoforge.llm.schemas import AnnotationReply, KeyPoseReply, Vector3

POSITION_TOLERANCE_MM = 5.0  # a listed pose this close to the recorded one counts as recalled
ROTATION_TOLERANCE_DEG = 5.0


class AnnotationRejected(AnnotationError):
    """An LLM annotation that the rules say to discard and make again."""


@dataclass(frozen=True)
class RepairedKeyPoses:
    """The key poses and description after repair, and what was repaired (for the provenance).

    Each pose and gripper command is the recorded one at its timestep; the description and
    the rules' texts write the recorded triple wherever they wrote a replaced one.
    """

    key_poses: tuple[KeyPose, ...]
    description: str
    replaced: tuple[int, ...]  # timesteps whose listed pose was replaced by the recorded one
    added: tuple[int, ...]  # timesteps added (first/last)


def vec(v: Vector3) -> np.ndarray:
    """A reply's 3-vector as an array."""
    return np.array([v.x, v.y, v.z], dtype=np.float64)


def recall_errors(reply: KeyPoseReply, recorded: np.ndarray, home: Rotation) -> tuple[Recall, ...]:
    """The triples of ``reply`` beyond tolerance of the ``recorded`` pose, in LLM units.

    Empty iff the LLM recalled the pose at its timestep; else the listed position and/or
    rotation, each with the recorded one, as :func:`correct_recalls` takes them.
    """
    position_mm, rotation_deg = vec(reply.position_mm), vec(reply.rotation_deg)
    listed = llm_to_pose(LLMPose(position_mm, rotation_deg), home)
    truth = Pose.from_pos_quat(recorded)
    shown = pose_to_llm(truth, home)
    distance_mm = float(np.linalg.norm(listed.position - truth.position)) * 1000.0
    angle_deg = np.degrees((listed.rotation.inv() * truth.rotation).magnitude())
    recalls = []
    if distance_mm > POSITION_TOLERANCE_MM:
        recalls.append(Recall(_triple(position_mm), _triple(shown.position_mm)))
    if angle_deg > ROTATION_TOLERANCE_DEG:
        recalls.append(Recall(_triple(rotation_deg), _triple(shown.euler_deg)))
    return tuple(recalls)


def _triple(values: np.ndarray) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in values)
    return x, y, z


def _rule(
    reply: KeyPoseReply, demo: Demo, index: int, text: str
) -> tuple[AdaptationRule, tuple[str, ...]]:
    objects = tuple(o for o in reply.objects if o in demo.object_poses)  # drop "table" and the like
    rule = reply.rule
    if rule.kind.needs_object:
        if rule.object is None or rule.object not in demo.object_poses:
            raise AnnotationRejected(
                f"key pose {index} (t={reply.timestep}) follows {rule.object!r}, "
                "which is not one of "
                f"the demo's objects {list(demo.object_names)}"
            )
        objects = objects if rule.object in objects else (*objects, rule.object)
        return AdaptationRule(kind=rule.kind, object=rule.object, text=text), objects
    return AdaptationRule(kind=rule.kind, text=text), objects


def _key_pose(reply: KeyPoseReply, demo: Demo, index: int, recalls: Sequence[Recall]) -> KeyPose:
    rule, objects = _rule(reply, demo, index, correct_recalls(reply.rule.text, recalls))
    return KeyPose(
        timestep=reply.timestep,
        pose=tuple(demo.eef_poses[reply.timestep]),
        gripper=float(demo.actions[reply.timestep, 7]),
        objects=objects,
        rule=rule,
    )


def _endpoint(demo: Demo, t: int) -> KeyPose:
    kind = AdaptationKind.START_POSE if t == 0 else AdaptationKind.FIXED_WORLD
    return KeyPose(
        timestep=t,
        pose=tuple(demo.eef_poses[t]),
        gripper=float(demo.actions[t, 7]),
        rule=AdaptationRule(kind=kind, text="added: the demo's " + ("start" if t == 0 else "end")),
    )


def _listed(reply: AnnotationReply, last: int) -> dict[int, tuple[int, KeyPoseReply]]:
    """The reply's key poses by timestep, each with its index (listed twice: the first)."""
    listed: dict[int, tuple[int, KeyPoseReply]] = {}
    for i, key in enumerate(reply.key_poses):
        if not 0 <= key.timestep <= last:
            raise AnnotationRejected(
                f"key pose {i} is at timestep {key.timestep}, outside the demo (0..{last})"
            )
        listed.setdefault(key.timestep, (i, key))
    return listed


def repair_key_poses(reply: AnnotationReply, demo: Demo, home: Rotation) -> RepairedKeyPoses:
    """Apply the repair and reject rules to ``reply`` for ``demo``."""
    last = len(demo) - 1
    listed = _listed(reply, last)
    errors = {t: recall_errors(key, demo.eef_poses[t], home) for t, (_, key) in listed.items()}
    recalls = [recall for found in errors.values() for recall in found]
    by_step = {t: _key_pose(key, demo, i, recalls) for t, (i, key) in listed.items()}
    added = [t for t in (0, last) if t not in by_step]
    for t in added:
        by_step[t] = _endpoint(demo, t)
    return RepairedKeyPoses(
        key_poses=tuple(by_step[t] for t in sorted(by_step)),
        description=correct_recalls(reply.description, recalls),
        replaced=tuple(t for t, found in errors.items() if found),
        added=tuple(added),
    )
