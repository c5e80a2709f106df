"""What every policy family shares: what it sees and predicts, validated at construction.

Pure Python (no torch), so configs can be built, checked and stored without the IL extra.
A family (:mod:`demoforge.policy.families`) subclasses :class:`PolicyConfig` with the size
of its network; the fields here decide the data the network is trained on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from enum import StrEnum
from typing import Any, ClassVar, Self


class RotationRepr(StrEnum):
    """How the policy predicts the goal orientation.

    ``rot6d``: the first two columns of the rotation matrix (continuous, Zhou et al. 2019),
    turned back into a rotation by Gram-Schmidt; ``quat``: the quaternion ``xyzw``, made
    sign-continuous in the data and normalised at the output.
    """

    ROT6D = "rot6d"
    QUAT = "quat"

    @property
    def dim(self) -> int:
        """Values per orientation."""
        return 6 if self is RotationRepr.ROT6D else 4


class ActionFrame(StrEnum):
    """The frame of the predicted goal positions.

    ``absolute``: world frame, as the dataset stores them; ``relative``: minus the
    end-effector position at the step the chunk is predicted from (orientation and gripper
    stay absolute). Near an object the motion is millimetres while the workspace is
    decimetres: a relative target keeps that motion resolvable after normalisation.
    """

    ABSOLUTE = "absolute"
    RELATIVE = "relative"


@dataclass(frozen=True)
class PolicyConfig:
    """The data a policy family learns from (a family's config adds its network's size).

    Attributes:
        chunk_size: ``K``, actions predicted per query.
        rotation: orientation representation of predicted actions.
        action_frame: frame of the predicted goal positions.
        object_poses: observe every object's pose at every step, as the simulator knows it
            (ground truth); without it the state is the robot's own (end-effector pose,
            gripper width) and the objects are known only from images.
        object_offsets: also observe every object's position minus the end effector's [m]
            (needs ``object_poses``).
        object_world_positions: observe every object's world position [m] (without it,
            only its offset from the end effector and its orientation).
        dropout: dropout of the network's hidden layers, in [0, 1).
        use_images: add a small conv encoder over ``camera``'s image.
        camera: the camera the image encoder reads.
        image_size: images are resized to ``image_size`` x ``image_size`` [px].
        image_channels: channels of the conv encoder's last layer.
        object_position_loss: weight of a training-only auxiliary loss: from the image's
            features alone, regress every object's world position (needs ``use_images``).
            The positions are training targets, never inputs: the network run on a robot
            is the same, and its checkpoint holds no part of the auxiliary head. Generated
            data knows every object's pose at every step; a policy that must find the
            objects in pixels learns from them where to look (0: no such loss).
    """

    family: ClassVar[str] = ""
    positive_ints: ClassVar[tuple[str, ...]] = ("chunk_size", "image_size", "image_channels")
    default_epochs: ClassVar[int] = 100
    """Passes over the data of a run given neither epochs nor steps: the step budget grows
    with the data. On stack at 100 demos 300 epochs did no better
    (benchmarks/results/il-ablation.md)."""
    min_steps: ClassVar[int] = 6000
    """The fewest optimiser steps of such a run, so that a small dataset is fitted too."""
    default_pretrain_scenes: ClassVar[int] = 0
    """Scenes the image encoder is pretrained on when a run does not say
    (``TrainConfig.pretrain_scenes``)."""
    has_position_head: ClassVar[bool] = False
    """Whether the family's network can grow a position head, which the position loss, the
    position inputs and the encoder's pretraining train."""
    absent_means: ClassVar[dict[str, Any]] = {}
    """Fields added after checkpoints were made, and the value an older checkpoint's config,
    which lacks them, was trained with (:meth:`from_dict`)."""

    chunk_size: int = 20
    rotation: RotationRepr = RotationRepr.ROT6D
    action_frame: ActionFrame = ActionFrame.ABSOLUTE
    object_poses: bool = True
    object_offsets: bool = False
    object_world_positions: bool = True
    dropout: float = 0.1
    use_images: bool = False
    camera: str = "overview"
    image_size: int = 64
    image_channels: int = 32
    object_position_loss: float = 0.0
    position_inputs: bool = False

    def __post_init__(self) -> None:
        name = type(self).__name__
        for field_name in self.positive_ints:
            value = getattr(self, field_name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name}.{field_name} must be a positive integer, got {value!r}")
        if not (isinstance(self.dropout, int | float) and 0.0 <= self.dropout < 1.0):
            raise ValueError(f"{name}.dropout must be in [0, 1), got {self.dropout!r}")
        for field_name, kind in (("rotation", RotationRepr), ("action_frame", ActionFrame)):
            value = getattr(self, field_name)
            try:
                object.__setattr__(self, field_name, kind(value))
            except ValueError:
                choices = ", ".join(k.value for k in kind)
                raise ValueError(
                    f"{name}.{field_name} must be one of {choices}, got {value!r}"
                ) from None
        if self.object_offsets and not self.object_poses:
            raise ValueError(f"{name}.object_offsets needs object_poses: offsets are object poses")
        if not isinstance(self.camera, str) or not self.camera:
            raise ValueError(f"{name}.camera must be a non-empty name, got {self.camera!r}")
        check_finite_nonnegative(self, "object_position_loss")
        if self.object_position_loss > 0.0 and not self.use_images:
            raise ValueError(
                f"{name}.object_position_loss trains the image features: it needs use_images"
            )
        if self.position_inputs and not self.use_images:
            raise ValueError(f"{name}.position_inputs are read from images: it needs use_images")
        if (self.object_position_loss > 0.0 or self.position_inputs) and not self.has_position_head:
            raise ValueError(
                f"{name}.object_position_loss must be 0 and position_inputs off: "
                f"{name.removesuffix('Config')} has no position head (the mlp and vision "
                "policies do)"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (stored in checkpoints)."""
        values = asdict(self)
        values["rotation"] = self.rotation.value
        values["action_frame"] = self.action_frame.value
        return values

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> Self:
        """Inverse of :meth:`to_dict`; an unknown key is an error naming the known ones.

        A field of :attr:`absent_means` that ``values`` lacks (an older checkpoint's) takes
        the value that checkpoint was made with, not today's default.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(
                f"unknown {cls.__name__} fields {unknown}; known fields: {', '.join(sorted(known))}"
            )
        return cls(**{**cls.absent_means, **values})


def check_finite_nonnegative(config: PolicyConfig, field_name: str) -> None:
    """Raise ``ValueError`` unless ``config.<field_name>`` is a finite number >= 0."""
    value = getattr(config, field_name)
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
        raise ValueError(
            f"{type(config).__name__}.{field_name} must be finite and >= 0, got {value!r}"
        )
