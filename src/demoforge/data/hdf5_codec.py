"""One :class:`~demoforge.core.Demo` <-> one ``data/demo_<i>`` group (robomimic/MimicGen).

The group layout (``T`` steps, ``n`` objects)::

    demo_<i>                      attrs: num_samples (int), scene (Scene JSON),
                                         success (bool; absent when unknown),
                                         source (str), object_names (JSON list)
    ├── actions                   (T, 8) float64  absolute EE goal: pos [m], quat xyzw, gripper
    ├── obs/robot0_eef_pos        (T, 3) float64  [m]
    ├── obs/robot0_eef_quat       (T, 4) float64  xyzw
    ├── obs/robot0_gripper_qpos   (T, 2) float64  each finger = width / 2 [m]
    ├── obs/object                (T, 7n) float64 pos + quat xyzw per object, object_names order
    ├── obs/<camera>_image        (T, H, W, 3) uint8, gzip, one frame per chunk
    ├── datagen_info/eef_pose     (T, 4, 4) float64  end effector to world
    ├── datagen_info/target_pose  (T, 4, 4) float64  the action's goal pose
    ├── datagen_info/gripper_action          (T, 1) float64  -1 open, +1 closed
    ├── datagen_info/object_poses/<name>     (T, 4, 4) float64  object to world
    ├── rewards                   (T,) float64  1.0 on the last step iff success
    └── dones                     (T,) int64    1 on the last step

A demo of ours (one with a ``scene``) reads back from ``actions`` and ``obs``, to the bit, so
that a replay repeats the run that wrote it; a MimicGen source file (no ``scene``), whose
``actions`` are 7-dim OSC deltas, reads from ``datagen_info`` into the same absolute 8-dim
actions. A demo must hold
every dataset above but the images (:func:`check_demo_datasets`); a MimicGen source (no
``scene`` attr) its ``actions`` and ``datagen_info``.
"""

from __future__ import annotations

import json
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from demoforge.core.demo import ACTION_DIM, POSE_DIM, Demo, Scene
from demoforge.core.pose import Pose
from demoforge.errors import DatasetError

IMAGE_SUFFIX = "_image"
# gzip level of the image chunks: level 1 writes a 128 x 128 demo of 164 frames in 21 ms where
# h5py's default level 4 takes 47 ms, for files 13% larger (measured on the stack task)
IMAGE_GZIP_LEVEL = 1
OPEN_WIDTH = 0.08  # [m] Panda finger opening assumed when only gripper commands are stored
MIMICGEN_SOURCE = "mimicgen"
# How far the datagen_info matrices may read from the exact datasets of a demo of ours: rounding
AGREE_M = 1e-9  # [m]
AGREE_DOT = 1e-12  # 1 - |q1 . q2|: a turn of (8e-12) ** 0.5 = 3e-6 rad
# The most one array of a demo may take when read (a 1000-step demo with two 256x256 cameras
# stores 393 MB of images): a file that declares more is refused before anything is allocated.
MAX_DATASET_BYTES = 2 * 2**30


# What every demo holds (relative to its group); each object's poses come on top.
SOURCE_DATASETS = (
    "actions", "datagen_info/eef_pose", "datagen_info/target_pose", "datagen_info/gripper_action",
)  # fmt: skip
# ... and what demoforge writes besides, required of its own demos (those with a scene)
WRITTEN_DATASETS = (
    *SOURCE_DATASETS, "obs/robot0_eef_pos", "obs/robot0_eef_quat", "obs/robot0_gripper_qpos",
    "obs/object", "rewards", "dones",
)  # fmt: skip


def pos_quat_to_matrices(pos_quat: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(T, 7)`` position + quaternion ``xyzw`` -> ``(T, 4, 4)`` homogeneous transforms."""
    matrices = np.zeros((len(pos_quat), 4, 4))
    matrices[:, :3, :3] = Rotation.from_quat(pos_quat[:, 3:7]).as_matrix()
    matrices[:, :3, 3] = pos_quat[:, :3]
    matrices[:, 3, 3] = 1.0
    return matrices


def matrices_to_pos_quat(matrices: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(T, 4, 4)`` homogeneous transforms -> ``(T, 7)`` position + canonical quat ``xyzw``."""
    quats = Rotation.from_matrix(matrices[:, :3, :3]).as_quat(canonical=True)
    return np.concatenate([matrices[:, :3, 3], quats], axis=1)


def _check_writable(demo: Demo) -> None:
    for kind, names in (("object", demo.object_names), ("camera", tuple(demo.images))):
        for name in names:
            if not name or "/" in name or name in (".", ".."):
                raise DatasetError(f"{kind} name {name!r} cannot be an HDF5 key (empty or '/')")
    norms = np.linalg.norm(demo.actions[:, 3:7], axis=1)
    if np.any(norms < 1e-9):
        step = int(np.argmax(norms < 1e-9))
        raise DatasetError(f"action quaternion at step {step} has zero norm")
    for cam, frames in demo.images.items():
        if 0 in frames.shape[1:3]:
            raise DatasetError(f"images[{cam!r}] has an empty frame shape {frames.shape}")


def write_demo_group(parent: h5py.Group, name: str, demo: Demo) -> None:
    """Write ``demo`` as the new group ``parent/name`` in the layout above."""
    _check_writable(demo)
    group = parent.create_group(name)
    group.attrs["num_samples"] = len(demo)
    group.attrs["scene"] = demo.scene.to_json()
    if demo.success is not None:
        group.attrs["success"] = bool(demo.success)
    group.attrs["source"] = demo.source
    group.attrs["object_names"] = json.dumps(list(demo.object_names))
    group.create_dataset("actions", data=demo.actions)
    _write_obs(group.create_group("obs"), demo)
    _write_datagen_info(group.create_group("datagen_info"), demo)
    rewards = np.zeros(len(demo))
    rewards[-1] = 1.0 if demo.success else 0.0
    dones = np.zeros(len(demo), dtype=np.int64)
    dones[-1] = 1
    group.create_dataset("rewards", data=rewards)
    group.create_dataset("dones", data=dones)


def _write_obs(obs: h5py.Group, demo: Demo) -> None:
    obs.create_dataset("robot0_eef_pos", data=demo.eef_poses[:, :3])
    obs.create_dataset("robot0_eef_quat", data=demo.eef_poses[:, 3:])
    fingers = np.repeat(demo.gripper_widths[:, None] / 2.0, 2, axis=1)
    obs.create_dataset("robot0_gripper_qpos", data=fingers)
    objects = [demo.object_poses[name] for name in demo.object_names]
    flat = np.concatenate(objects, axis=1) if objects else np.zeros((len(demo), 0))
    obs.create_dataset("object", data=flat)
    for cam, frames in demo.images.items():
        obs.create_dataset(
            f"{cam}{IMAGE_SUFFIX}",
            data=frames,
            chunks=(1, *frames.shape[1:]),
            compression="gzip",
            compression_opts=IMAGE_GZIP_LEVEL,
        )


def _write_datagen_info(info: h5py.Group, demo: Demo) -> None:
    info.create_dataset("eef_pose", data=pos_quat_to_matrices(demo.eef_poses))
    info.create_dataset("target_pose", data=pos_quat_to_matrices(demo.actions[:, :7]))
    info.create_dataset("gripper_action", data=demo.actions[:, 7:8])
    poses = info.create_group("object_poses")
    for name, values in demo.object_poses.items():
        poses.create_dataset(name, data=pos_quat_to_matrices(values))


def attr_text(node: h5py.HLObject, key: str) -> str | None:
    """Return a string attribute (``str`` or ``bytes`` on disk), or ``None`` when absent."""
    if key not in node.attrs:
        return None
    value = node.attrs[key]
    if isinstance(value, bytes | np.bytes_):
        return bytes(value).decode("utf-8")
    return str(value)


def _no_dataset(where: str, folder: str, key: str) -> DatasetError:
    return DatasetError(f"{where} has no dataset {key!r} (in group {folder!r})")


def check_demo_datasets(group: h5py.Group, where: str) -> None:
    """Raise a :class:`DatasetError` naming the first dataset the demo ``group`` lacks.

    Every demo needs :data:`SOURCE_DATASETS` and each object's poses; one demoforge wrote
    (it has a ``scene``) all of :data:`WRITTEN_DATASETS`. Only names are looked up.
    """
    if not isinstance(group.get("datagen_info"), h5py.Group):
        raise DatasetError(
            f"{where} has no 'datagen_info' group; demoforge reads poses from it "
            "(prepare robomimic files with MimicGen's prepare_src_dataset.py)"
        )
    required = WRITTEN_DATASETS if "scene" in group.attrs else SOURCE_DATASETS
    poses = [f"datagen_info/object_poses/{name}" for name in read_object_names(group)]
    for path in (*required, *poses):
        if not isinstance(group.get(path), h5py.Dataset):  # named as _dataset names it
            first, _, rest = path.partition("/")  # key within its top group: obs, datagen_info
            folder, key = (f"{group.name}/{first}", rest) if rest else (group.name, first)
            raise _no_dataset(where, folder, key)


def _dataset(group: h5py.Group, key: str, where: str) -> NDArray[Any]:
    item = group.get(key)
    if not isinstance(item, h5py.Dataset):
        raise _no_dataset(where, group.name, key)
    size = int(np.prod(item.shape, dtype=np.float64)) * item.dtype.itemsize  # no overflow
    if size > MAX_DATASET_BYTES:
        raise DatasetError(
            f"{where}: {group.name}/{key} declares {item.shape} {item.dtype} "
            f"({size / 2**30:.1f} GiB), over the {MAX_DATASET_BYTES / 2**30:.0f} GiB a demo's "
            "array may take"
        )
    return np.asarray(item[()])


def _pose_matrices(group: h5py.Group, key: str, where: str) -> NDArray[np.float64]:
    matrices = _dataset(group, key, where).astype(np.float64)
    if matrices.ndim != 3 or matrices.shape[1:] != (4, 4):
        raise DatasetError(f"{where}: {group.name}/{key} must be (T, 4, 4), got {matrices.shape}")
    if not np.all(np.isfinite(matrices)):
        raise DatasetError(f"{where}: {group.name}/{key} contains NaN or infinite values")
    with np.errstate(all="ignore"):
        improper = np.flatnonzero(~(np.linalg.det(matrices[:, :3, :3]) > 1e-6))
    if len(improper):
        raise DatasetError(
            f"{where}: {group.name}/{key} at step {improper[0]} is not a rotation "
            "(determinant <= 0)"
        )
    return matrices_to_pos_quat(matrices)


def _exact_arrays(
    group: h5py.Group, names: list[str], where: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """EE poses (T, 7), actions (T, 8) and object poses, as :func:`write_demo_group` wrote them."""
    arrays = {
        key: _dataset(group, key, where).astype(np.float64)
        for key in ("actions", "obs/robot0_eef_pos", "obs/robot0_eef_quat", "obs/object")
    }
    steps = len(arrays["actions"])
    wanted = {
        "actions": (steps, ACTION_DIM), "obs/robot0_eef_pos": (steps, 3),
        "obs/robot0_eef_quat": (steps, 4), "obs/object": (steps, POSE_DIM * len(names)),
    }  # fmt: skip
    for key, shape in wanted.items():
        if arrays[key].shape != shape:
            got = arrays[key].shape
            raise DatasetError(f"{where}: {group.name}/{key} must be {shape}, got {got}")
        if not np.all(np.isfinite(arrays[key])):
            raise DatasetError(f"{where}: {group.name}/{key} contains NaN or infinite values")
    eef = np.concatenate([arrays["obs/robot0_eef_pos"], arrays["obs/robot0_eef_quat"]], axis=1)
    flat = arrays["obs/object"]
    objects = {n: flat[:, POSE_DIM * i : POSE_DIM * (i + 1)] for i, n in enumerate(names)}
    return eef, arrays["actions"], objects


def _check_agree(
    exact: NDArray[np.float64], matrices: NDArray[np.float64], where: str, ours: str, theirs: str
) -> None:
    """Raise unless two readings of the same poses (``(T, >=7)``) agree to rounding."""
    if len(exact) != len(matrices):
        raise DatasetError(f"{where}: {ours} has {len(exact)} steps but {theirs} {len(matrices)}")
    moved = np.abs(exact[:, :3] - matrices[:, :3]).max(axis=1) > AGREE_M
    turned = np.abs(np.sum(exact[:, 3:7] * matrices[:, 3:7], axis=1)) < 1.0 - AGREE_DOT
    bad = np.flatnonzero(moved | turned)
    if len(bad):
        raise DatasetError(f"{where}: {ours} and {theirs} disagree from step {bad[0]} on")


def read_object_names(group: h5py.Group) -> list[str]:
    """Return a demo group's object names: its ``object_names`` attr, else its pose keys."""
    text = attr_text(group, "object_names")
    if text is not None:
        return [str(name) for name in json.loads(text)]
    poses = group.get("datagen_info/object_poses")
    return sorted(poses.keys()) if isinstance(poses, h5py.Group) else []


def read_success(group: h5py.Group) -> bool | None:
    """Return the ``success`` attr of a demo group, ``None`` when unknown (MimicGen sources)."""
    return bool(group.attrs["success"]) if "success" in group.attrs else None


def read_source(group: h5py.Group) -> str:
    """Return the ``source`` attr; a group without a ``scene`` attr is a MimicGen source."""
    source = attr_text(group, "source")
    if source:
        return source
    return MIMICGEN_SOURCE if "scene" not in group.attrs else "unknown"


def _gripper_widths(group: h5py.Group, commands: NDArray[np.float64], where: str) -> NDArray[Any]:
    if isinstance(group.get("obs/robot0_gripper_qpos"), h5py.Dataset):
        fingers = _dataset(group, "obs/robot0_gripper_qpos", where).astype(np.float64)
        # |q1| + |q2|: ours stores +w/2 twice, robosuite stores (+w/2, -w/2).
        return np.abs(fingers.reshape(len(fingers), -1)).sum(axis=1)
    return np.where(commands > 0.0, 0.0, OPEN_WIDTH)


def _images(group: h5py.Group, where: str) -> dict[str, NDArray[Any]]:
    obs = group.get("obs")
    if not isinstance(obs, h5py.Group):
        return {}
    keys = [k for k in obs if k.endswith(IMAGE_SUFFIX) and isinstance(obs[k], h5py.Dataset)]
    return {k[: -len(IMAGE_SUFFIX)]: _dataset(obs, k, where) for k in keys}


def read_demo_group(group: h5py.Group, env_name: str, where: str) -> Demo:
    """Decode one demo group; ``where`` (file and demo) prefixes every error message."""
    check_demo_datasets(group, where)
    info = group["datagen_info"]
    eef = _pose_matrices(info, "eef_pose", where)
    target = _pose_matrices(info, "target_pose", where)
    commands = _dataset(info, "gripper_action", where).astype(np.float64).reshape(len(target), -1)
    actions = np.concatenate([target, commands[:, :1]], axis=1)
    names = read_object_names(group)
    objects = {name: _pose_matrices(info, f"object_poses/{name}", where) for name in names}
    scene_json = attr_text(group, "scene")
    if scene_json is not None:
        # one of ours: its actions and observations as written, to the bit (the matrices of
        # datagen_info, checked above for MimicGen's readers, come back an ulp off, which a
        # contact-rich replay can grow into a different outcome)
        scene = Scene.from_json(scene_json)
        exact = _exact_arrays(group, names, where)
        _check_agree(exact[0], eef, where, "obs/robot0_eef_pos and _quat", "datagen_info/eef_pose")
        _check_agree(exact[1], actions, where, "actions", "datagen_info/target_pose")
        for name in names:
            _check_agree(
                exact[2][name],
                objects[name],
                where,
                "obs/object",
                f"datagen_info/object_poses/{name}",
            )
        eef, actions, objects = exact
    else:
        first = {name: Pose.from_pos_quat(poses[0]) for name, poses in objects.items()}
        scene = Scene(task=env_name, object_poses=first)
    demo = Demo(
        task=env_name,
        scene=scene,
        eef_poses=eef,
        gripper_widths=_gripper_widths(group, commands[:, 0], where),
        actions=actions,
        object_poses=objects,
        images=_images(group, where),
        success=read_success(group),
        source=read_source(group),
    )
    stored = group.attrs.get("num_samples")
    if stored is not None and int(stored) != len(demo):
        raise DatasetError(f"{where}: num_samples is {int(stored)} but the data has {len(demo)}")
    return demo
