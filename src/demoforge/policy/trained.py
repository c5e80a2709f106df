"""A trained policy: the network with everything needed to read observations and write goals."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from demoforge.core import Observation
from demoforge.envs.registry import task_spec
from demoforge.policy.config import PolicyConfig
from demoforge.policy.dataset import DatasetStats
from demoforge.policy.errors import CheckpointError, PolicyError
from demoforge.policy.features import ObsLayout
from demoforge.policy.image_encoder import prepare_images
from demoforge.policy.network import PolicyNetwork


@dataclass(frozen=True, eq=False)
class TrainedPolicy:
    """A :class:`PolicyNetwork` (in eval mode) with its config, data statistics and task.

    ``training`` holds what training recorded (epochs, seed, demo count, scene seeds of the
    training demos, RNG states).
    """

    model: PolicyNetwork
    config: PolicyConfig
    stats: DatasetStats
    task: str
    training: dict[str, Any] = field(default_factory=dict)

    @property
    def layout(self) -> ObsLayout:
        """The observation layout the network was trained on."""
        return self.stats.layout

    def check_task(self, task: str, source: str = "this policy") -> None:
        """Raise :class:`CheckpointError` unless ``task`` is one the network was trained for.

        Its objects must be the training task's (for a policy that observes their poses, they
        decide the observation's size and meaning), and so must the camera it reads.
        """
        spec = task_spec(task)
        objects = self.layout.object_names or tuple(task_spec(self.task).object_names)
        wanted = ObsLayout.for_task(task, self.layout.camera)
        if wanted.object_names != objects:
            raise CheckpointError(self._other_observations(task, wanted, source))
        camera = self.layout.camera
        if camera is not None and camera not in spec.cameras:
            raise CheckpointError(
                f"{source} reads camera {camera!r} images{self.layout.frame_size()}, as its "
                f"training data had; task {task!r} has no such camera (it has "
                f"{', '.join(spec.cameras)}): train on images of one of those (demoforge "
                "render DATA --out NEW.hdf5 --camera NAME)"
            )

    def _other_observations(self, task: str, wanted: ObsLayout, source: str) -> str:
        if not self.layout.object_names:
            return (
                f"{source} was trained on task {self.task!r}, whose scenes hold "
                f"{', '.join(task_spec(self.task).object_names)}; task {task!r} holds "
                f"{', '.join(wanted.object_names)}"
            )
        if wanted.state_dim != self.layout.state_dim:
            return (
                f"{source} was trained on task {self.task!r} with observations of "
                f"{self.layout.describe()}; task {task!r} gives {wanted.describe()}"
            )
        return (  # the same size: only the objects tell them apart
            f"{source} was trained on task {self.task!r}, whose observations hold "
            f"{', '.join(self.layout.object_names)}; task {task!r} holds "
            f"{', '.join(wanted.object_names)} in their place ({wanted.state_dim} values each, "
            "which mean other things)"
        )

    @torch.no_grad()
    def predict(self, obs: Observation) -> NDArray[np.float64]:
        """The chunk ``(K, A)`` for ``obs``, as encoded absolute actions in ``action_norm`` units.

        Whatever the network's frame, the chunk comes back absolute, so chunks predicted at
        different steps can be ensembled.
        """
        state = self.stats.state_norm.normalize(self.layout.observation_state(obs))
        images = None
        if self.config.use_images:
            frame = obs.images.get(self.config.camera)
            if frame is None:
                raise PolicyError(
                    f"the policy reads camera {self.config.camera!r}, which this observation "
                    f"lacks (it has {sorted(obs.images) or 'no images'}); render every step"
                )
            shape = tuple(np.shape(frame)[:2])
            if self.layout.image_shape is not None and shape != self.layout.image_shape:
                (h, w), (th, tw) = shape, self.layout.image_shape
                raise PolicyError(
                    f"this observation's {self.config.camera!r} image is {w}x{h} px; the policy "
                    f"was trained on {tw}x{th} px images of it: render the camera at that size"
                )
            images = prepare_images(np.asarray(frame)[None], self.config.image_size)
        x = torch.from_numpy(state).float()[None]
        targets = self.stats.target_norm.denormalize(self.model.predict(x, images)[0].numpy())
        encoded = self.stats.codec.from_frame(targets, obs.eef_pose.position)
        return self.stats.action_norm.normalize(encoded)

    def decode(self, normalised: NDArray[np.float64]) -> NDArray[np.float64]:
        """Normalised action vectors ``(..., A)`` -> absolute goals ``(..., 8)``."""
        return self.stats.codec.decode(self.stats.action_norm.denormalize(normalised))
