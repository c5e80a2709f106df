"""The chunked MLP network: state (and image features) -> ``K`` actions, trained with L1.

No latent and no attention: on low-dimensional states a residual MLP fits the data's one
motion as well as ACT does at a fraction of the compute (benchmarks/results/il-ablation.md).
An image enters as the whole flattened feature map of a small conv stack
(:class:`~demoforge.policy.image_encoder.ConvImageFeatures`) or as spatial-softmax keypoints
(:class:`~demoforge.policy.image_encoder.KeypointImageFeatures`): both keep where in the image
each thing is, what a policy that sees objects only in images must read.
"""

from __future__ import annotations

import torch
from torch import nn

from demoforge.policy.dataset import Batch
from demoforge.policy.image_encoder import ConvImageFeatures, KeypointImageFeatures
from demoforge.policy.mlp.config import MLPConfig
from demoforge.policy.network import LossTerms, PolicyNetwork, masked_l1, reset_common_


class _Block(nn.Module):
    """``x + W2 · dropout(GELU(W1 · LayerNorm(x)))``."""

    def __init__(self, width: int, dropout: float) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.LayerNorm(width),
            nn.Linear(width, width),
            nn.GELU(),
            nn.Dropout(dropout),
            nn.Linear(width, width),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.body(x)


class ChunkMLP(PolicyNetwork):
    """A residual MLP for states ``(B, D)``, optional images ``(B, 3, S, S)``."""

    config: MLPConfig

    def __init__(
        self, config: MLPConfig, state_dim: int, action_dim: int, generator: torch.Generator
    ) -> None:
        super().__init__()
        self.config, self.state_dim, self.action_dim = config, state_dim, action_dim
        width = config.hidden
        self.image_encoder: nn.Module | None = None
        if config.use_images and config.image_features == "keypoints":
            self.image_encoder = KeypointImageFeatures(
                config.image_size, config.image_channels, width, config.keypoints
            )
        elif config.use_images:
            self.image_encoder = ConvImageFeatures(config.image_size, config.image_channels, width)
        self.state_in = nn.Linear(state_dim, width)
        self.blocks = nn.Sequential(
            *(_Block(width, config.dropout) for _ in range(config.n_blocks))
        )
        self.head = nn.Sequential(
            nn.LayerNorm(width), nn.Linear(width, config.chunk_size * action_dim)
        )
        reset_common_(self, generator)

    def forward(self, states: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        """The chunks ``(B, K, A)``; the image's features are added to the state's."""
        x = self.state_in(states)
        if self.image_encoder is not None:
            if images is None:
                raise ValueError("this policy reads images; pass images (B, 3, S, S)")
            x = x + self.image_encoder(images)
        out = self.head(self.blocks(x))
        return out.view(states.shape[0], self.config.chunk_size, self.action_dim)

    def loss(self, batch: Batch, generator: torch.Generator) -> LossTerms:
        """Masked L1 between the predicted and the demonstrated chunk."""
        l1 = masked_l1(self(batch.states, batch.images), batch.chunks, batch.pad)
        return LossTerms(l1, l1, torch.zeros(()))

    def predict(self, states: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        """The chunks for ``states``."""
        return self(states, images)
