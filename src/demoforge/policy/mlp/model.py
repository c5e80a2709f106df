"""The chunked MLP network: state (and image features) -> ``K`` actions, trained with L1.

No latent and no attention: on low-dimensional states a residual MLP fits the data's one
motion as well as ACT does at a fraction of the compute (benchmarks/results/il-ablation.md).
An image enters as the whole flattened feature map of a small conv stack
(:class:`~demoforge.policy.image_encoder.ConvImageFeatures`) or as spatial-softmax keypoints
(:class:`~demoforge.policy.image_encoder.KeypointImageFeatures`): both keep where in the image
each thing is, what a policy that sees objects only in images must read. With an auxiliary
position loss, a head regresses every object's position from those features during
training (``PolicyConfig.object_position_loss``; ``MLPConfig.position_head`` may give it a
hidden layer); it is not part of the policy that runs.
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
        self,
        config: MLPConfig,
        state_dim: int,
        action_dim: int,
        generator: torch.Generator,
        object_dim: int = 0,
    ) -> None:
        super().__init__()
        self.config, self.state_dim, self.action_dim = config, state_dim, action_dim
        width = config.hidden
        self.image_encoder: nn.Module | None = None
        if config.use_images and config.image_features == "keypoints":
            self.image_encoder = KeypointImageFeatures(
                config.image_size,
                config.image_channels,
                width,
                config.keypoints,
                config.keypoint_presence,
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
        self.position_head: nn.Module | None = None
        self.position_in: nn.Module | None = None
        if object_dim:
            if self.image_encoder is None:
                raise ValueError("an auxiliary position head reads image features: use_images")
            layers: list[nn.Module] = [nn.LayerNorm(width)]
            if config.position_head == "mlp":
                layers += [nn.Linear(width, width), nn.GELU()]
            self.position_head = nn.Sequential(*layers, nn.Linear(width, object_dim))
            if config.position_inputs:
                self.position_in = nn.Linear(object_dim, width)
        elif config.position_inputs:
            raise ValueError("position_inputs need a position head: pass object_dim")
        # the head is part of the policy that runs only when the policy reads its estimate
        self.training_only = () if config.position_inputs else ("position_head",)
        reset_common_(self, generator)

    def _chunks_and_features(
        self, states: torch.Tensor, images: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The chunks ``(B, K, A)`` and the image's features ``(B, width)`` (None without)."""
        x, features = self.state_in(states), None
        if self.image_encoder is not None:
            if images is None:
                raise ValueError("this policy reads images; pass images (B, 3, S, S)")
            features = self.image_encoder(images)
            x = x + features
            if self.position_in is not None and self.position_head is not None:
                x = x + self.position_in(self.position_head(features).detach())
        out = self.head(self.blocks(x))
        return out.view(states.shape[0], self.config.chunk_size, self.action_dim), features

    def forward(self, states: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        """The chunks ``(B, K, A)``; the image's features are added to the state's."""
        return self._chunks_and_features(states, images)[0]

    def loss(self, batch: Batch, generator: torch.Generator) -> LossTerms:
        """Masked L1 between the predicted and the demonstrated chunk.

        With a position head, plus ``object_position_loss`` times the L1 of the objects'
        positions it reads from the image features.
        """
        chunks, features = self._chunks_and_features(batch.states, batch.images)
        l1 = masked_l1(chunks, batch.chunks, batch.pad)
        total = l1
        weight = self.config.object_position_loss
        if weight > 0.0 and self.position_head is not None and features is not None:
            if batch.object_positions is None:
                raise ValueError("a policy with a position loss trains on object positions")
            aux = self._position_l1(features, batch.object_positions)
            total = l1 + weight * aux
        return LossTerms(total, l1, torch.zeros(()))

    def position_loss(self, images: torch.Tensor, positions: torch.Tensor) -> torch.Tensor:
        """The L1 of the objects' positions the position head reads from ``images`` alone."""
        if self.image_encoder is None or self.position_head is None:
            raise ValueError("this network has no image encoder with a position head")
        return self._position_l1(self.image_encoder(images), positions)

    def _position_l1(self, features: torch.Tensor, positions: torch.Tensor) -> torch.Tensor:
        assert self.position_head is not None
        return (self.position_head(features) - positions).abs().mean()

    def predict(self, states: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        """The chunks for ``states``."""
        return self(states, images)
