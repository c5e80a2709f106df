"""Training data for ACT: demos -> statistics and normalised (state, action chunk) samples.

Every step ``t`` of every demo is a sample: its state, and the chunk of the ``K`` actions
``t .. t+K-1`` in the config's action frame (relative to the end effector at ``t``, or
absolute). A chunk that runs past the demo's end repeats the last action and marks the
extra steps as padding, which the loss ignores (ACT's ``is_pad``). Every sample is built
once, as tensors, before training: a minibatch is one indexing of them.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from demoforge.core import Demo
from demoforge.data.hdf5_layout import dataset_summary, iter_demos
from demoforge.envs.registry import task_spec
from demoforge.policy.config import ActionFrame, PolicyConfig
from demoforge.policy.errors import PolicyError
from demoforge.policy.features import ActionCodec, ObsLayout, delta_actions
from demoforge.policy.image_encoder import prepare_images
from demoforge.policy.normalize import DeltaScale, Normalizer


def load_training_demos(path: str | os.PathLike[str], num_demos: int | None) -> list[Demo]:
    """The first ``num_demos`` successful demos of the dataset (all of them for ``None``)."""
    summary = dataset_summary(path)
    available = sum(record.success is not False for record in summary.demos)
    wanted = available if num_demos is None else num_demos
    if available == 0 or wanted > available:
        fewer = f"train on fewer (--num-demos {available}), or " if available else ""
        raise PolicyError(
            f"{path} holds {available} successful demos of {summary.env_name!r}; "
            f"training asked for {wanted}: {fewer}make more (a run's demos grow with "
            f"demoforge generate ... --out {Path(path).parent} --num-demos {max(wanted, 1)} "
            "--resume)"
        )
    demos: list[Demo] = []
    for demo in iter_demos(path):
        if demo.success is not False:
            demos.append(demo)
        if len(demos) == wanted:
            break
    return demos


IDLE_MOTION = 5e-4
"""[m] Below this, per control step, the end effector, the fingers and every object count as
still (the arm settles to well under it when it waits)."""


def active_steps(demo: Demo, tolerance: float = IDLE_MOTION) -> NDArray[np.intp]:
    """The steps of ``demo`` that are not idle, in order.

    A step is idle when nothing moves by ``tolerance`` until the next step (end effector,
    finger opening, every object) and its gripper command is the previous step's: a wait.
    From one unchanging state a demo waits for a while and then moves on, which a policy of
    the state alone cannot imitate: it learns to wait there forever (OpenVLA drops such
    no-op steps for the same reason). The first and last steps are always kept.
    """
    eef = np.asarray(demo.eef_poses)[:, :3]
    moved = np.linalg.norm(np.diff(eef, axis=0), axis=1) >= tolerance
    moved |= np.abs(np.diff(np.asarray(demo.gripper_widths))) >= tolerance
    for poses in demo.object_poses.values():
        moved |= np.linalg.norm(np.diff(np.asarray(poses)[:, :3], axis=0), axis=1) >= tolerance
    command = np.sign(np.asarray(demo.actions)[:, 7])
    new_command = np.r_[True, command[1:] != command[:-1]]
    keep = np.r_[moved, True] | new_command
    return np.flatnonzero(keep)


def without_idle_steps(demo: Demo, tolerance: float = IDLE_MOTION) -> Demo:
    """``demo`` with its idle steps (:func:`active_steps`) removed."""
    keep = active_steps(demo, tolerance)
    if len(keep) == len(demo):
        return demo
    return dataclasses.replace(
        demo,
        eef_poses=demo.eef_poses[keep],
        gripper_widths=demo.gripper_widths[keep],
        actions=demo.actions[keep],
        object_poses={name: poses[keep] for name, poses in demo.object_poses.items()},
        images={camera: frames[keep] for camera, frames in demo.images.items()},
    )


@dataclass(frozen=True, eq=False)
class DatasetStats:
    """What training learns about its data, all of it stored in the checkpoint.

    ``action_norm`` normalises encoded absolute actions (the units temporal ensembling and
    the ensemble work in); ``target_norm`` normalises the network's targets, in the codec's
    frame.
    """

    layout: ObsLayout
    codec: ActionCodec
    state_norm: Normalizer
    action_norm: Normalizer
    target_norm: Normalizer
    delta_scale: DeltaScale
    n_demos: int
    n_frames: int
    scene_seeds: tuple[int, ...]


def _demo_targets(demo: Demo, codec: ActionCodec, chunk_size: int) -> NDArray[np.float64]:
    """Chunks ``(T, K, A)`` of ``demo`` in the codec's frame, padded with the last action."""
    encoded = codec.encode(demo.actions)
    index, _ = chunk_indices([len(demo)], chunk_size)
    return codec.to_frame(encoded[index], np.asarray(demo.eef_poses)[:, None, :3])


def fit_statistics(demos: Sequence[Demo], layout: ObsLayout, config: PolicyConfig) -> DatasetStats:
    """Per-dimension statistics of states, encoded actions, targets and delta actions."""
    codec = ActionCodec.fitted(config.rotation, demos[0].actions, config.action_frame)
    encoded = [codec.encode(d.actions) for d in demos]
    targets = [_demo_targets(d, codec, config.chunk_size).reshape(-1, codec.dim) for d in demos]
    return DatasetStats(
        layout=layout,
        codec=codec,
        state_norm=Normalizer.fit([layout.demo_states(d) for d in demos]),
        action_norm=Normalizer.fit(encoded),
        target_norm=Normalizer.fit(targets),
        delta_scale=DeltaScale.fit([delta_actions(d.actions, d.eef_poses) for d in demos]),
        n_demos=len(demos),
        n_frames=sum(len(d) for d in demos),
        scene_seeds=tuple(int(d.scene.seed) for d in demos if d.scene.seed is not None),
    )


def missing_images(
    config: PolicyConfig, where: str, has: Sequence[str], data: str = "DATA"
) -> PolicyError:
    """The error for data without the camera images ``config`` reads: how to make them."""
    held = f"it has {', '.join(sorted(has))}" if has else "it has no images"
    return PolicyError(
        f"the policy reads camera {config.camera!r} images, which {where} lacks ({held}): "
        "make the data with demoforge generate ... --images, or draw them into a copy with "
        f"demoforge render {data} --out NEW.hdf5 --camera {config.camera} --size "
        f"{config.image_size}"
    )


def camera_frame_shape(demos: Sequence[Demo], config: PolicyConfig) -> tuple[int, int]:
    """``(height, width)`` [px] of every demo's frames of the camera ``config`` reads."""
    shapes = set()
    for i, demo in enumerate(demos):
        if config.camera not in demo.images:
            raise missing_images(config, f"demo {i}", list(demo.images))
        shapes.add(tuple(int(n) for n in np.shape(demo.images[config.camera])[1:3]))
    if len(shapes) != 1:
        sizes = ", ".join(f"{w}x{h}" for h, w in sorted(shapes))
        raise PolicyError(
            f"the demos' {config.camera!r} images come in several sizes ({sizes} px); a "
            "policy trains on one: draw them again at one size with demoforge render --size"
        )
    ((height, width),) = shapes
    return height, width


def observation_layout(task: str, config: PolicyConfig, demos: Sequence[Demo]) -> ObsLayout:
    """What a policy of ``config`` trained on ``demos`` of ``task`` observes."""
    return ObsLayout.for_task(
        task,
        config.camera if config.use_images else None,
        config.object_offsets,
        config.object_world_positions,
        object_poses=config.object_poses,
        image_shape=camera_frame_shape(demos, config) if config.use_images else None,
    )


class Batch(NamedTuple):
    """One minibatch: states ``(B, D)``, chunks ``(B, K, A)``, padding ``(B, K)``, images.

    ``object_positions`` ``(B, 3 n)``: every object's world position, the target of a
    policy's training-only auxiliary loss (``PolicyConfig.object_position_loss``), else None.
    """

    states: torch.Tensor
    chunks: torch.Tensor
    pad: torch.Tensor
    images: torch.Tensor | None
    object_positions: torch.Tensor | None = None


@dataclass(frozen=True, eq=False)
class ChunkData:
    """All samples as tensors."""

    states: torch.Tensor  # (N, D) float32, normalised
    chunks: torch.Tensor  # (N, K, A) float32, normalised targets
    pad: torch.Tensor  # (N, K) bool
    images: torch.Tensor | None  # (N, 3, S, S) uint8
    object_positions: torch.Tensor | None = None  # (N, 3 n) float32, auxiliary targets

    def __len__(self) -> int:
        return int(self.states.shape[0])

    def batch(self, rows: torch.Tensor) -> Batch:
        """The samples ``rows``."""
        images = self.images[rows] if self.images is not None else None
        positions = self.object_positions
        return Batch(
            self.states[rows],
            self.chunks[rows],
            self.pad[rows],
            images,
            positions[rows] if positions is not None else None,
        )


def chunk_indices(lengths: Sequence[int], chunk_size: int) -> tuple[np.ndarray, np.ndarray]:
    """``(N, K)`` flat action rows of every sample's chunk, and which of them are padding."""
    index, pad, offset = [], [], 0
    steps = np.arange(chunk_size)
    for length in lengths:
        ahead = np.arange(length)[:, None] + steps[None, :]
        index.append(offset + np.minimum(ahead, length - 1))
        pad.append(ahead >= length)
        offset += length
    return np.concatenate(index), np.concatenate(pad)


POSITION_TARGET_SCALE = 0.05
"""[m] One unit of an auxiliary position target: the width of a block. A fixed scale, not the
data's spread: a block resting on the table barely moves in z, and its spread would magnify
the physics' sub-millimetre jitter into the loss."""


def position_dim(task: str) -> int:
    """Values of ``task``'s position targets: every object's position (3 each)."""
    return 3 * len(task_spec(task).object_names)


def scaled_positions(positions: ArrayLike, task: str) -> NDArray[np.float64]:
    """Object positions ``(..., 3 n)`` [m] as position targets.

    From the centre of ``task``'s workspace, in units of :data:`POSITION_TARGET_SCALE`.
    """
    workspace = task_spec(task).workspace
    middle = (np.asarray(workspace.low) + np.asarray(workspace.high)) / 2.0
    centre = np.tile(middle, np.shape(positions)[-1] // 3)
    return (np.asarray(positions, dtype=np.float64) - centre) / POSITION_TARGET_SCALE


def position_targets(demos: Sequence[Demo], task: str) -> NDArray[np.float64]:
    """``(N, 3 n)``: every step's object world positions, scaled.

    The targets of the auxiliary loss (:func:`scaled_positions`), in the objects' roles in
    each demo's scene (:meth:`TaskSpec.objects_by_role`): on stack-flipped the bottom block
    comes first whatever its colour, so the encoder must read the ghosts' colours to place it.
    """
    spec = task_spec(task)
    positions = np.concatenate(
        [np.concatenate([np.asarray(d.object_poses[n])[:, :3]
                         for n in spec.objects_by_role(d.scene.params)], axis=1)
         for d in demos]
    )  # fmt: skip
    return scaled_positions(positions, task)


def build_chunk_data(demos: Sequence[Demo], stats: DatasetStats, config: PolicyConfig) -> ChunkData:
    """Normalised samples of ``demos``.

    Images only when ``config.use_images``; object positions only for a policy with an
    auxiliary position loss.
    """
    states = np.concatenate(
        [stats.state_norm.normalize(stats.layout.demo_states(d)) for d in demos]
    )
    chunks = np.concatenate(
        [
            stats.target_norm.normalize(_demo_targets(d, stats.codec, config.chunk_size))
            for d in demos
        ]
    )
    _, pad = chunk_indices([len(d) for d in demos], config.chunk_size)
    images = None
    if config.use_images:
        camera_frame_shape(demos, config)
        images = torch.cat(
            [prepare_images(d.images[config.camera], config.image_size) for d in demos]
        )
    positions = None
    if config.object_position_loss > 0.0:
        positions = torch.from_numpy(position_targets(demos, stats.layout.task)).float()
    return ChunkData(
        torch.from_numpy(states).float(),
        torch.from_numpy(chunks).float(),
        torch.from_numpy(pad),
        images,
        positions,
    )


@dataclass(frozen=True, eq=False)
class EEFShift:
    """Corrective augmentation: move the observed end effector, keep the demonstrated goals.

    Each sample's end-effector position is shifted by ``delta ~ N(0, std² I)`` [m]: its
    world position by ``+delta``, every object offset by ``-delta``, and a relative target
    by ``-delta`` (an absolute target stays). The goal the sample is labelled with is then
    the demonstrated one seen from a state the demos never visit, so the policy learns to
    steer back onto the demonstrated path instead of drifting off it (as DART's noise
    injection teaches, without collecting data again). Held objects are not moved with the
    end effector: a shift of millimetres leaves them inside the fingers.
    """

    state_gain: torch.Tensor  # (3, D) normalised state change per metre of shift
    target_gain: torch.Tensor  # (3, A) normalised target change per metre of shift
    std: float

    @classmethod
    def for_data(cls, stats: DatasetStats, std: float) -> EEFShift:
        """The shift for data normalised by ``stats``."""
        state_gain = np.zeros((3, stats.layout.state_dim))
        eef, offsets = stats.layout.eef_position_columns(), stats.layout.offset_columns()
        for axis in range(3):
            state_gain[axis, eef[axis]] = 1.0
            state_gain[axis, offsets[axis]] = -1.0
        target_gain = np.zeros((3, stats.codec.dim))
        if stats.codec.frame is ActionFrame.RELATIVE:
            target_gain[:, :3] = -np.eye(3)
        return cls(
            torch.from_numpy(state_gain / stats.state_norm.std).float(),
            torch.from_numpy(target_gain / stats.target_norm.std).float(),
            std,
        )

    def apply(self, batch: Batch, generator: torch.Generator) -> Batch:
        """``batch`` with every sample shifted by its own draw."""
        delta = torch.randn((len(batch.states), 3), generator=generator) * self.std
        return batch._replace(
            states=batch.states + delta @ self.state_gain,
            chunks=batch.chunks + (delta @ self.target_gain)[:, None, :],
        )
