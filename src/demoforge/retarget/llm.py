"""The LLM retargeter G (paper §III-B): one call per new scene.

The model sees the annotated demo (description, key poses with their objects and rules),
the demo's first scene, the new scene's first observation, and the images (the new scene
now, the demo's first and last). It answers one pose per key pose. The answer is checked
for count and order here and for finiteness and the workspace by
:func:`~demoforge.retarget.base.validate_key_poses` before anything moves.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from demoforge.annotate.llm_repair import vec
from demoforge.annotate.summary import gripper_word, scene_row
from demoforge.core.annotation import Annotation, validate_against
from demoforge.core.demo import Demo, Observation
from demoforge.core.pose import Pose
from demoforge.geometry.llm_units import LLMPose, llm_to_pose, pose_to_llm
from demoforge.llm.client import LLMClient
from demoforge.llm.messages import ChatMessage
from demoforge.llm.prompts import load_prompt
from demoforge.llm.schemas import RetargetReply
from demoforge.retarget.base import Retargeter, RetargetError, RetargetResult


def key_pose_rows(annotation: Annotation, home: Rotation) -> str:
    """The annotation's key poses as JSON lines, in LLM units."""
    rows = []
    for i, key in enumerate(annotation.key_poses):
        llm = pose_to_llm(Pose.from_pos_quat(key.pose), home)
        rows.append(
            json.dumps(
                {
                    "index": i,
                    "t": key.timestep,
                    "ee_mm": [round(float(v), 1) for v in llm.position_mm],
                    "ee_deg": [round(float(v), 1) for v in llm.euler_deg],
                    "gripper": gripper_word(key.gripper),
                    "objects": list(key.objects),
                    "rule": {
                        "kind": key.rule.kind.value,
                        "object": key.rule.object,
                        "text": key.rule.text,
                    },
                }
            )
        )
    return "\n".join(rows)


def _images(first_obs: Observation, demo: Demo, camera: str) -> tuple[np.ndarray, ...]:
    if camera not in first_obs.images or camera not in demo.images:
        raise RetargetError(
            f"LLM retargeting needs {camera!r} images of the new scene and of the demo"
        )
    frames = demo.images[camera]
    return (np.asarray(first_obs.images[camera]), np.asarray(frames[0]), np.asarray(frames[-1]))


def reply_to_key_poses(reply: RetargetReply, annotation: Annotation, home: Rotation) -> np.ndarray:
    """The reply's poses ``(K, 7)`` in annotation order; wrong count or indices → RetargetError."""
    expected = len(annotation.key_poses)
    indices = [k.index for k in reply.key_poses]
    if sorted(indices) != list(range(expected)):
        raise RetargetError(
            f"the LLM answered key poses {indices}, expected each of 0..{expected - 1} once"
        )
    ordered = sorted(reply.key_poses, key=lambda k: k.index)
    poses = []
    for key in ordered:
        values = np.concatenate([vec(key.position_mm), vec(key.rotation_deg)])
        if not np.all(np.isfinite(values)):
            raise RetargetError(f"new key pose {key.index} is not finite: {values.tolist()}")
        poses.append(llm_to_pose(LLMPose(values[:3], values[3:]), home).as_pos_quat())
    return np.stack(poses)


class LLMRetargeter(Retargeter):
    """G on an OpenAI-compatible LLM; ``home`` is the first pose of the first source demo."""

    name = "llm"

    def __init__(
        self,
        client: LLMClient,
        task_description: str,
        home: Rotation,
        prompt_dir: Path | None = None,
        camera: str = "overview",
    ) -> None:
        self.client = client
        self.task_description = task_description
        self.home = home
        self.camera = camera
        self.prompt = load_prompt("retarget", prompt_dir)

    def retarget(
        self, annotation: Annotation, demo: Demo, first_obs: Observation
    ) -> RetargetResult:
        """Ask the LLM for the new key poses of the scene of ``first_obs``."""
        validate_against(annotation, demo)
        system, user = self.prompt.render(
            task_description=self.task_description,
            description=annotation.description or "(none)",
            key_poses=key_pose_rows(annotation, self.home),
            demo_first_scene=json.dumps(scene_row(demo.observation(0), self.home)),
            new_scene=json.dumps(scene_row(first_obs, self.home)),
            last_index=len(annotation.key_poses) - 1,
        )
        messages = [
            ChatMessage("system", system),
            ChatMessage("user", user, _images(first_obs, demo, self.camera)),
        ]
        reply = self.client.complete(messages, RetargetReply, name="retarget")
        try:
            poses = reply_to_key_poses(reply.parsed, annotation, self.home)
        except RetargetError:
            self.client.discard(reply)  # a rerun asks again instead of reading it back
            raise
        return RetargetResult(poses, np.array(annotation.timesteps, dtype=np.int64))
