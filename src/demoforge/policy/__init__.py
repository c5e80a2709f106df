"""Imitation learning on generated data, the feed-forward agent and the ensemble (§III-E).

Policy families (:mod:`~demoforge.policy.families`) live one per folder: ``act/`` (ACT, a
transformer CVAE), ``mlp/`` (a chunked residual MLP, the default) and ``vision/`` (the
chunked MLP over camera images and the robot's own state, no object poses). Modules that need
torch (the ``il`` extra) are imported only when used: each family's ``model`` (its
network), :mod:`~demoforge.policy.training` (``train_policy``),
:mod:`~demoforge.policy.checkpoint` (``save_checkpoint``, ``load_checkpoint``),
:mod:`~demoforge.policy.il_agent` (``ILAgent``). Everything else (configs, features,
normalisation, temporal ensembling, the heading test, the feed-forward and ensemble agents,
evaluation) is numpy only.
"""

from demoforge.policy.act.config import ACTConfig
from demoforge.policy.agent import Agent
from demoforge.policy.config import ActionFrame, PolicyConfig, RotationRepr
from demoforge.policy.errors import CheckpointError, PolicyError
from demoforge.policy.families import FAMILIES, PolicyFamily, policy_family
from demoforge.policy.heading import (
    Heading,
    HeadingConfig,
    Verdict,
    chunk_heading,
    first_rejoin,
    judge,
    plan_grasps,
)
from demoforge.policy.mlp.config import MLPConfig
from demoforge.policy.temporal import (
    AdaptiveEnsembler,
    ExponentialEnsembler,
    NewestChunk,
    TemporalConfig,
    TemporalKind,
    make_ensembler,
)
from demoforge.policy.vision.config import VisionConfig

__all__ = [
    "FAMILIES",
    "ACTConfig",
    "ActionFrame",
    "MLPConfig",
    "PolicyConfig",
    "PolicyFamily",
    "policy_family",
    "AdaptiveEnsembler",
    "Agent",
    "CheckpointError",
    "ExponentialEnsembler",
    "NewestChunk",
    "Heading",
    "HeadingConfig",
    "PolicyError",
    "RotationRepr",
    "TemporalConfig",
    "TemporalKind",
    "VisionConfig",
    "Verdict",
    "chunk_heading",
    "first_rejoin",
    "judge",
    "make_ensembler",
    "plan_grasps",
]
