"""What the LLM must answer, as pydantic schemas sent as structured-output JSON schemas.

Units are the LLM-facing ones: millimetres, Euler angles in degrees (extrinsic ``xyz``),
end-effector rotation relative to the home pose. Every reply starts with free ``reasoning``
so the model can think before it commits to numbers.
"""

from __future__ import annotations

from enum import StrEnum

from pydantic import BaseModel, ConfigDict, Field

from demoforge.core.annotation import AdaptationKind


class _Reply(BaseModel):
    # JSON as Python reads it allows NaN and Infinity: no reply may carry them into a pose.
    model_config = ConfigDict(extra="ignore", allow_inf_nan=False)


class Vector3(BaseModel):
    """Three finite numbers (a position in mm or Euler angles in degrees)."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False)
    x: float
    y: float
    z: float


class KeyframeSelection(_Reply):
    """Query 1: the timesteps worth looking at more closely."""

    reasoning: str = Field(description="Think step by step about the phases of the task first.")
    timesteps: list[int] = Field(description="Important timesteps, in increasing order.")


class GripperState(StrEnum):
    """The gripper command at a key pose."""

    OPEN = "open"
    CLOSED = "closed"


class RuleReply(_Reply):
    """How a key pose must change when the scene changes."""

    kind: AdaptationKind = Field(
        description="follow_object | offset_from_object | fixed_world | start_pose"
    )
    object: str | None = Field(default=None, description="The object the rule refers to, if any.")
    text: str = Field(default="", description="The rule in words.")


class KeyPoseReply(_Reply):
    """One key pose as the LLM lists it."""

    timestep: int
    position_mm: Vector3
    rotation_deg: Vector3 = Field(description="End-effector rotation relative to the home pose.")
    gripper: GripperState
    objects: list[str] = Field(
        default_factory=list, description="Objects this key pose relates to."
    )
    rule: RuleReply


class AnnotationReply(_Reply):
    """Query 2: the annotated demo."""

    reasoning: str = Field(description="Think about each key pose and what it depends on first.")
    description: str = Field(
        description="The demo in words: phases, what each key pose achieves. No numbers."
    )
    key_poses: list[KeyPoseReply]


class NewKeyPose(_Reply):
    """One retargeted key pose."""

    index: int = Field(description="The key pose's index in the annotation, from 0.")
    position_mm: Vector3
    rotation_deg: Vector3 = Field(description="End-effector rotation relative to the home pose.")


class RetargetReply(_Reply):
    """Query G: the key poses for the new scene, one per annotated key pose, in order."""

    reasoning: str = Field(
        description="Compare the new scene with the demo's first; reason about each key pose."
    )
    key_poses: list[NewKeyPose]


class SceneObject(_Reply):
    """An object the task needs, as perception will search for it."""

    name: str
    colour: str


class ObjectList(_Reply):
    """Query for perception: the task's objects, named with their colour."""

    reasoning: str
    objects: list[SceneObject]
