"""The size of the chunked-MLP policy (pure Python, no torch)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal, get_args

from demoforge.policy.config import ActionFrame, PolicyConfig

ImageFeatures = Literal["flat", "keypoints"]
PositionHead = Literal["linear", "mlp"]


@dataclass(frozen=True)
class MLPConfig(PolicyConfig):
    """A residual MLP that regresses the ``K``-action chunk with an L1 loss (no latent).

    Its defaults are the recipe the IL ablation chose (benchmarks/results/il-ablation.md):
    goal positions relative to the end effector and object offsets in the observation.

    Attributes (beyond :class:`~demoforge.policy.config.PolicyConfig`'s):
        hidden: width of every hidden layer.
        n_blocks: residual blocks (each LayerNorm, Linear, GELU, dropout, Linear).
        image_features: how an image becomes features (with ``use_images``): ``flat``, the
            flattened map of four stride-2 convolutions
            (:class:`~demoforge.policy.image_encoder.ConvImageFeatures`), or ``keypoints``,
            spatial-softmax keypoints of a map four times finer
            (:class:`~demoforge.policy.image_encoder.KeypointImageFeatures`).
        keypoints: keypoints of ``image_features="keypoints"``.
        keypoint_presence: with keypoints, each keypoint's map also gives its largest logit:
            what is there, beside where.
        position_head: the auxiliary position head (with ``object_position_loss``):
            ``linear``, or ``mlp`` (one hidden GELU layer of ``hidden`` units), which can
            pick one object's position by what else the image shows (stack-flipped's bottom
            block is blue or green by the goal's colours; a linear head cannot choose).
    """

    family: ClassVar[str] = "mlp"
    has_position_head: ClassVar[bool] = True
    absent_means: ClassVar[dict[str, Any]] = {
        "keypoint_presence": False,
        "position_head": "linear",
    }  # the networks before these settings
    positive_ints: ClassVar[tuple[str, ...]] = (
        *PolicyConfig.positive_ints,
        "hidden",
        "n_blocks",
        "keypoints",
    )

    chunk_size: int = 20
    action_frame: ActionFrame = ActionFrame.RELATIVE
    object_offsets: bool = True
    dropout: float = 0.0
    hidden: int = 256
    n_blocks: int = 3
    image_features: ImageFeatures = "flat"
    keypoints: int = 32
    keypoint_presence: bool = False
    position_head: PositionHead = "linear"

    def __post_init__(self) -> None:
        super().__post_init__()
        name = type(self).__name__
        for field_name, kind in (
            ("image_features", ImageFeatures),
            ("position_head", PositionHead),
        ):
            value, choices = getattr(self, field_name), get_args(kind)
            if value not in choices:
                raise ValueError(
                    f"{name}.{field_name} must be {' or '.join(choices)}, got {value!r}"
                )
        if not isinstance(self.keypoint_presence, bool):
            raise ValueError(
                f"{name}.keypoint_presence must be True or False, got {self.keypoint_presence!r}"
            )
        if self.keypoint_presence and self.image_features != "keypoints":
            raise ValueError(f"{name}.keypoint_presence needs image_features='keypoints'")
