"""The ACT network: a CVAE whose encoder reads the action chunk and whose decoder predicts it.

Training (Zhao et al. 2023): the CVAE encoder, a transformer over ``[CLS, state, a_1..a_K]``,
gives ``q(z | state, chunk) = N(mu, diag(exp(logvar)))``; ``z`` is sampled from it; the
decoder, a transformer encoder over ``[z, state, image tokens]`` and a transformer decoder
with ``K`` learned queries, predicts the chunk. The loss is ``L1 + kl_weight · KL(q || N(0, I))``
over the non-padded actions. At inference ``z = 0``, the prior's mean.

Every tensor is in normalised units. All initial weights come from a ``torch.Generator``.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import nn

from demoforge.policy.act.config import ACTConfig
from demoforge.policy.dataset import Batch
from demoforge.policy.image_encoder import ConvImageEncoder
from demoforge.policy.network import LossTerms, PolicyNetwork, masked_l1, reset_common_


class ACTOutput(NamedTuple):
    """Predicted chunk ``(B, K, A)`` and the CVAE posterior (``None`` at inference)."""

    actions: torch.Tensor
    mu: torch.Tensor | None
    logvar: torch.Tensor | None


def _encoder(config: ACTConfig, layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(
        config.d_model,
        config.n_heads,
        config.dim_feedforward,
        config.dropout,
        batch_first=True,
        norm_first=True,
    )
    return nn.TransformerEncoder(
        layer, layers, norm=nn.LayerNorm(config.d_model), enable_nested_tensor=False
    )


class ACTModel(PolicyNetwork):
    """ACT for states ``(B, D)``, optional images ``(B, 3, S, S)``, chunks ``(B, K, A)``."""

    config: ACTConfig

    def __init__(
        self, config: ACTConfig, state_dim: int, action_dim: int, generator: torch.Generator
    ) -> None:
        super().__init__()
        d, k = config.d_model, config.chunk_size
        self.config, self.state_dim, self.action_dim = config, state_dim, action_dim
        # CVAE encoder q(z | state, chunk)
        self.vae_cls = nn.Parameter(torch.zeros(1, 1, d))
        self.vae_state = nn.Linear(state_dim, d)
        self.vae_action = nn.Linear(action_dim, d)
        self.vae_pos = nn.Parameter(torch.zeros(1, 2 + k, d))
        self.vae_encoder = _encoder(config, config.n_vae_layers)
        self.latent_head = nn.Linear(d, 2 * config.latent_dim)
        # decoder p(chunk | z, state, image)
        self.image_encoder = (
            ConvImageEncoder(config.image_size, config.image_channels, d)
            if config.use_images
            else None
        )
        n_image = self.image_encoder.n_tokens if self.image_encoder is not None else 0
        self.latent_in = nn.Linear(config.latent_dim, d)
        self.state_in = nn.Linear(state_dim, d)
        self.memory_pos = nn.Parameter(torch.zeros(1, 2 + n_image, d))
        self.encoder = _encoder(config, config.n_encoder_layers)
        self.queries = nn.Parameter(torch.zeros(1, k, d))
        layer = nn.TransformerDecoderLayer(
            d, config.n_heads, config.dim_feedforward, config.dropout,
            batch_first=True, norm_first=True,
        )  # fmt: skip
        self.decoder = nn.TransformerDecoder(layer, config.n_decoder_layers, nn.LayerNorm(d))
        self.action_head = nn.Linear(d, action_dim)
        self.reset_parameters(generator)

    @torch.no_grad()
    def reset_parameters(self, generator: torch.Generator) -> None:
        """Xavier-uniform matrices, zero biases, unit LayerNorms, N(0, 0.02²) embeddings."""
        reset_common_(self, generator)
        for embedding in (self.vae_cls, self.vae_pos, self.memory_pos, self.queries):
            embedding.normal_(0.0, 0.02, generator=generator)

    def encode(
        self, state: torch.Tensor, actions: torch.Tensor, pad: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior ``(mu, logvar)`` ``(B, latent)`` of the chunk; ``pad`` ``(B, K)`` bool."""
        b = state.shape[0]
        tokens = torch.cat(
            [
                self.vae_cls.expand(b, -1, -1),
                self.vae_state(state)[:, None],
                self.vae_action(actions),
            ],
            dim=1,
        )
        keep = torch.zeros(b, 2, dtype=torch.bool, device=state.device)
        mask = torch.cat([keep, pad], dim=1)
        encoded = self.vae_encoder(tokens + self.vae_pos, src_key_padding_mask=mask)
        mu, logvar = self.latent_head(encoded[:, 0]).chunk(2, dim=-1)
        return mu, logvar

    def decode(
        self, state: torch.Tensor, z: torch.Tensor, images: torch.Tensor | None = None
    ) -> torch.Tensor:
        """The chunk ``(B, K, A)`` for latent ``z`` ``(B, latent)``."""
        memory = [self.latent_in(z)[:, None], self.state_in(state)[:, None]]
        if self.image_encoder is not None:
            if images is None:
                raise ValueError("this policy reads images; pass images (B, 3, S, S)")
            memory.append(self.image_encoder(images))
        encoded = self.encoder(torch.cat(memory, dim=1) + self.memory_pos)
        queries = self.queries.expand(state.shape[0], -1, -1)
        return self.action_head(self.decoder(queries, encoded))

    def forward(
        self,
        state: torch.Tensor,
        actions: torch.Tensor | None = None,
        pad: torch.Tensor | None = None,
        images: torch.Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> ACTOutput:
        """With ``actions`` (training): sample ``z`` from the posterior; without: ``z = 0``."""
        if actions is None:
            z = torch.zeros(state.shape[0], self.config.latent_dim, device=state.device)
            return ACTOutput(self.decode(state, z, images), None, None)
        if pad is None:
            pad = torch.zeros(actions.shape[:2], dtype=torch.bool, device=actions.device)
        mu, logvar = self.encode(state, actions, pad)
        noise = torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)
        z = mu + torch.exp(0.5 * logvar) * noise
        return ACTOutput(self.decode(state, z, images), mu, logvar)

    def loss(self, batch: Batch, generator: torch.Generator) -> LossTerms:
        """The CVAE loss of ``batch``, ``z`` sampled from the posterior."""
        output = self(batch.states, batch.chunks, batch.pad, batch.images, generator)
        return cvae_loss(output, batch.chunks, batch.pad, self.config.kl_weight)

    def predict(self, states: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        """The chunks with the latent at the prior's mean."""
        return self(states, images=images).actions


def cvae_loss(
    output: ACTOutput, target: torch.Tensor, pad: torch.Tensor, kl_weight: float
) -> LossTerms:
    """Masked L1 over the real (non-padded) actions plus ``kl_weight`` times the KL term."""
    if output.mu is None or output.logvar is None:
        raise ValueError("the CVAE loss needs the posterior: call the model with actions")
    l1 = masked_l1(output.actions, target, pad)
    mu, logvar = output.mu, output.logvar
    kl = (-0.5 * (1.0 + logvar - mu.pow(2) - logvar.exp())).sum(dim=-1).mean()
    return LossTerms(l1 + kl_weight * kl, l1, kl)
