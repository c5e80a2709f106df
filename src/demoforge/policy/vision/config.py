"""The vision policy's config: what it sees is fixed, its size is the MLP's (pure Python)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from demoforge.policy.mlp.config import ImageFeatures, MLPConfig, PositionHead


@dataclass(frozen=True)
class VisionConfig(MLPConfig):
    """The chunked MLP given what the paper's policy is given: images and the robot's state.

    The state is the robot's own (end-effector pose, gripper width); of the objects it sees
    only what ``camera`` shows, so it runs where no object pose is measured at every step
    (paper §III-A: poses exist for a scene's first observation only). Its network is
    :class:`~demoforge.policy.mlp.model.ChunkMLP`, with the image's spatial-softmax keypoints
    (robomimic's image features) added to the state's. ``image_size`` 84 px is the
    DrQ/robomimic size; training moves each image by a random shift of up to
    ``TrainConfig.image_shift`` pixels. Its encoder is first pretrained to find every object
    in 10,000 scenes the simulator draws, and keeps learning to find them in the demos'
    frames (``object_position_loss``): on stack at 100 demos 80 % against 52 % with keypoints
    alone and 40 % with flat features alone (benchmarks/results/il-ablation.md, round 5).
    Each keypoint also gives how strongly its map finds what it looks for
    (``keypoint_presence``), and the position head has a hidden layer (``position_head``):
    so the features can say which block is which, which on stack-flipped only the goal's
    colours show (round 6).
    """

    family: ClassVar[str] = "vision"
    default_epochs: ClassVar[int] = 30
    """A vision policy trains 10x slower than the state policy: its budget is the state
    policy's fewest steps, 6000 (on stack, every count up to about 400 demos), and 30 passes
    beyond (benchmarks/results/il-ablation.md: at 100 demos 30 epochs learnt nothing)."""

    default_pretrain_scenes: ClassVar[int] = 10_000
    """Drawn and learnt (2000 steps) in 7.6 minutes beside another job on a 2-core machine, of
    a 25-minute run on stack-flipped at 200 demos."""

    object_poses: bool = False
    object_offsets: bool = False
    object_world_positions: bool = False
    use_images: bool = True
    image_size: int = 84
    image_features: ImageFeatures = "keypoints"
    keypoint_presence: bool = True
    position_head: PositionHead = "mlp"
    object_position_loss: float = 1.0

    def __post_init__(self) -> None:
        # what it sees first: a vision policy without images fails on that, not on its parts
        if self.object_poses or not self.use_images:
            raise ValueError(
                "VisionConfig sees camera images and the robot's own state only: "
                f"object_poses must be False and use_images True, got {self.object_poses!r} "
                f"and {self.use_images!r} (a policy given object poses is --policy mlp or act)"
            )
        super().__post_init__()
