"""The base of every policy family's network: a loss to train on, a chunk to act with.

A subclass provides :meth:`PolicyNetwork.loss` (one minibatch's loss terms, in normalised
units) and :meth:`PolicyNetwork.predict` (the chunk for a batch of states, deterministic).
Its constructor takes ``(config, state_dim, action_dim, generator)`` and draws every initial
weight from ``generator``; a family with an auxiliary position head
(``PolicyConfig.object_position_loss``) also takes ``object_dim``, the values of the position
target, and names that head in :attr:`PolicyNetwork.training_only`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import NamedTuple

import torch
from torch import nn

from demoforge.policy.config import PolicyConfig
from demoforge.policy.dataset import Batch


class LossTerms(NamedTuple):
    """``total = l1 + kl_weight · kl`` (scalars; ``kl`` is 0 for a family without a latent)."""

    total: torch.Tensor
    l1: torch.Tensor
    kl: torch.Tensor


class PolicyNetwork(nn.Module, ABC):
    """States ``(B, D)`` (and images ``(B, 3, S, S)``) -> action chunks ``(B, K, A)``."""

    config: PolicyConfig
    training_only: tuple[str, ...] = ()
    """Submodules that only training uses: a checkpoint leaves their weights out (a network
    whose checkpoint keeps its position head is built with ``object_dim`` when read)."""

    def deployed_state_dict(self) -> dict[str, torch.Tensor]:
        """The weights a checkpoint keeps: all but those of :attr:`training_only`."""
        return {
            key: value
            for key, value in self.state_dict().items()
            if key.split(".", 1)[0] not in self.training_only
        }

    @abstractmethod
    def loss(self, batch: Batch, generator: torch.Generator) -> LossTerms:
        """The training loss of ``batch`` (dropout and any latent noise drawn here)."""

    @abstractmethod
    def predict(self, states: torch.Tensor, images: torch.Tensor | None = None) -> torch.Tensor:
        """The chunks ``(B, K, A)`` for ``states`` (deterministic: call in eval mode)."""


def masked_l1(predicted: torch.Tensor, target: torch.Tensor, pad: torch.Tensor) -> torch.Tensor:
    """Mean absolute error over the real (non-padded) actions of ``(B, K, A)`` chunks."""
    real = (~pad).unsqueeze(-1).to(target.dtype)
    return ((predicted - target).abs() * real).sum() / (real.sum() * target.shape[-1])


def xavier_(weight: torch.Tensor, generator: torch.Generator) -> None:
    """Xavier-uniform initialisation drawn from ``generator``."""
    receptive = weight[0][0].numel() if weight.dim() > 2 else 1
    fan_in, fan_out = weight.shape[1] * receptive, weight.shape[0] * receptive
    bound = math.sqrt(6.0 / (fan_in + fan_out))
    weight.uniform_(-bound, bound, generator=generator)


@torch.no_grad()
def reset_common_(module: nn.Module, generator: torch.Generator) -> None:
    """Xavier-uniform matrices, zero biases and unit LayerNorms throughout ``module``."""
    for part in module.modules():
        if isinstance(part, nn.LayerNorm):
            part.weight.fill_(1.0)
            part.bias.zero_()
        elif isinstance(part, nn.Linear | nn.Conv2d):
            xavier_(part.weight, generator)
            if part.bias is not None:
                part.bias.zero_()
        elif isinstance(part, nn.MultiheadAttention) and part.in_proj_weight is not None:
            xavier_(part.in_proj_weight, generator)
            if part.in_proj_bias is not None:
                part.in_proj_bias.zero_()
