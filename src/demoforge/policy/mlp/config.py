"""The size of the chunked-MLP policy (pure Python, no torch)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from demoforge.policy.config import ActionFrame, PolicyConfig


@dataclass(frozen=True)
class MLPConfig(PolicyConfig):
    """A residual MLP that regresses the ``K``-action chunk with an L1 loss (no latent).

    Its defaults are the recipe the IL ablation chose (benchmarks/results/il-ablation.md):
    goal positions relative to the end effector and object offsets in the observation.

    Attributes (beyond :class:`~demoforge.policy.config.PolicyConfig`'s):
        hidden: width of every hidden layer.
        n_blocks: residual blocks (each LayerNorm, Linear, GELU, dropout, Linear).
    """

    family: ClassVar[str] = "mlp"
    positive_ints: ClassVar[tuple[str, ...]] = (*PolicyConfig.positive_ints, "hidden", "n_blocks")

    chunk_size: int = 20
    action_frame: ActionFrame = ActionFrame.RELATIVE
    object_offsets: bool = True
    dropout: float = 0.0
    hidden: int = 256
    n_blocks: int = 3
