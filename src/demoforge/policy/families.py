"""The registry of policy families: one name, one config class, one network (lazily loaded).

A new family is one folder (``config.py`` with a :class:`~demoforge.policy.config.PolicyConfig`
subclass, ``model.py`` with a :class:`~demoforge.policy.network.PolicyNetwork` subclass)
and one entry here, or, from another package, one :func:`register_family` call or a
``demoforge.policies`` entry point (see :mod:`demoforge.plugins`).

Everything else (``train --policy``, checkpoints, evaluation) asks this
registry; configs are pure Python, networks import torch only when built.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from demoforge.plugins import PluginError, load_plugins
from demoforge.policy.act.config import ACTConfig
from demoforge.policy.config import PolicyConfig
from demoforge.policy.errors import PolicyError
from demoforge.policy.mlp.config import MLPConfig
from demoforge.policy.vision.config import VisionConfig
from demoforge.text import did_you_mean

if TYPE_CHECKING:
    import torch

    from demoforge.policy.network import PolicyNetwork


@dataclass(frozen=True)
class PolicyFamily:
    """A registered family: its config class and the ``module:Class`` of its network."""

    name: str
    config: type[PolicyConfig]
    network: str
    summary: str


FAMILIES: dict[str, PolicyFamily] = {
    family.name: family
    for family in (
        PolicyFamily(
            "mlp",
            MLPConfig,
            "demoforge.policy.mlp.model:ChunkMLP",
            "residual MLP over the robot's state and every object's ground-truth pose, "
            "action chunks, L1 (the default)",
        ),
        PolicyFamily(
            "act",
            ACTConfig,
            "demoforge.policy.act.model:ACTModel",
            "action-chunking transformer trained as a CVAE (Zhao et al. 2023), over the "
            "robot's state and every object's ground-truth pose",
        ),
        PolicyFamily(
            "vision",
            VisionConfig,
            "demoforge.policy.mlp.model:ChunkMLP",
            "the residual MLP over camera images and the robot's own state, no object poses",
        ),
    )
}
DEFAULT_FAMILY = "mlp"


def register_family(family: PolicyFamily) -> PolicyFamily:
    """Add ``family``; a name already taken is an error."""
    if family.name in FAMILIES and FAMILIES[family.name] != family:
        raise PolicyError(f"a policy family named {family.name!r} is registered already")
    FAMILIES[family.name] = family
    return family


def policy_family(name: str) -> PolicyFamily:
    """The family called ``name``; an unknown name is a :class:`PolicyError` listing them."""
    if name not in FAMILIES:
        for where, found in load_plugins("policies"):
            if not isinstance(found, PolicyFamily):
                raise PluginError(f"{where} is not a PolicyFamily")
            register_family(found)
    try:
        return FAMILIES[name]
    except KeyError:
        raise PolicyError(
            f"unknown policy {name!r}{did_you_mean(name, FAMILIES)} (policies: "
            f"{', '.join(FAMILIES)})"
        ) from None


def family_of(config: PolicyConfig) -> PolicyFamily:
    """The registered family of ``config``."""
    return policy_family(type(config).family)


def config_from_dict(name: str, values: Mapping[str, Any]) -> PolicyConfig:
    """The config of family ``name`` from its :meth:`~PolicyConfig.to_dict` form."""
    return policy_family(name).config.from_dict(values)


def build_network(
    config: PolicyConfig,
    state_dim: int,
    action_dim: int,
    generator: torch.Generator,
    object_dim: int = 0,
) -> PolicyNetwork:
    """A fresh network of ``config``'s family, its initial weights drawn from ``generator``.

    ``object_dim`` > 0: with the auxiliary position head that training uses
    (``config.object_position_loss``); a network to run, read from a checkpoint, has none.
    """
    module_name, class_name = family_of(config).network.split(":")
    network_class = getattr(importlib.import_module(module_name), class_name)
    extra = {"object_dim": object_dim} if object_dim else {}
    network: PolicyNetwork = network_class(config, state_dim, action_dim, generator, **extra)
    return network
