"""The size and objective of the ACT policy (pure Python, no torch)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from demoforge.policy.config import PolicyConfig, check_finite_nonnegative


@dataclass(frozen=True)
class ACTConfig(PolicyConfig):
    """An action-chunking transformer trained as a CVAE (Zhao et al. 2023, ACT).

    Attributes (beyond :class:`~demoforge.policy.config.PolicyConfig`'s):
        d_model: width of every token [features].
        n_heads: attention heads (must divide ``d_model``).
        dim_feedforward: hidden width of each transformer layer's MLP.
        n_encoder_layers: layers of the decoder side's encoder over (latent, state, image).
        n_decoder_layers: layers of the decoder that turns ``K`` queries into actions.
        n_vae_layers: layers of the CVAE encoder over (CLS, state, action chunk).
        latent_dim: size of the style latent ``z``.
        kl_weight: weight of the KL term in ``L1 + kl_weight · KL`` (ACT: 10).
    """

    family: ClassVar[str] = "act"
    positive_ints: ClassVar[tuple[str, ...]] = (
        *PolicyConfig.positive_ints,
        "d_model",
        "n_heads",
        "dim_feedforward",
        "n_encoder_layers",
        "n_decoder_layers",
        "n_vae_layers",
        "latent_dim",
    )

    d_model: int = 128
    n_heads: int = 4
    dim_feedforward: int = 256
    n_encoder_layers: int = 2
    n_decoder_layers: int = 2
    n_vae_layers: int = 1
    latent_dim: int = 32
    kl_weight: float = 10.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.d_model % self.n_heads:
            raise ValueError(
                f"ACTConfig.d_model ({self.d_model}) must be divisible by "
                f"ACTConfig.n_heads ({self.n_heads})"
            )
        check_finite_nonnegative(self, "kl_weight")
