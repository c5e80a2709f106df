"""Import an external end-effector trajectory from CSV: pure parsing and validation.

The CSV has a header row naming at least the columns ``t, x, y, z, gripper`` (any order,
case-insensitive, extra columns ignored) and optionally ``qx, qy, qz, qw``:

- ``t`` time [s], strictly increasing (any origin, any rate);
- ``x, y, z`` end-effector position in the world frame [m];
- ``qx, qy, qz, qw`` orientation quaternion ``xyzw`` (normalised on import);
- ``gripper`` command in [-1, 1] (-1 open, +1 closed), or, with ``gripper_width=True``,
  finger opening [m] (0 closed .. ``max_gripper_width`` open).

:func:`resample_to_steps` then rescales the trajectory in time to a task's step budget,
giving the absolute end-effector goal actions ``(n_steps, 8)`` demoforge executes.
Every problem with the file is a :class:`~demoforge.errors.TrajectoryImportError` whose
message names the file and, where relevant, the line and column.
"""

from __future__ import annotations

import csv
import itertools
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation, Slerp

from demoforge.errors import TrajectoryImportError

REQUIRED_COLUMNS = ("t", "x", "y", "z", "gripper")
QUAT_COLUMNS = ("qx", "qy", "qz", "qw")
PANDA_MAX_GRIPPER_WIDTH = 0.08  # [m] full finger opening of the Franka Panda hand
# The most samples a trajectory file may hold (100 s at 1 kHz); reading stops past it, so a
# larger file costs neither the time nor the memory of reading it whole.
MAX_TRAJECTORY_ROWS = 100_000
IDENTITY_QUAT = (0.0, 0.0, 0.0, 1.0)  # xyzw


@dataclass(frozen=True, eq=False)
class ImportedTrajectory:
    """A validated end-effector trajectory; arrays are read-only.

    ``times`` ``(N,)`` [s] strictly increasing; ``poses`` ``(N, 7)`` position [m] +
    unit quaternion ``xyzw``; ``gripper_commands`` ``(N,)`` in [-1, 1] (-1 open).
    """

    times: NDArray[np.float64]
    poses: NDArray[np.float64]
    gripper_commands: NDArray[np.float64]

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=np.float64).reshape(-1)
        poses = np.array(self.poses, dtype=np.float64)
        gripper = np.array(self.gripper_commands, dtype=np.float64).reshape(-1)
        if len(times) == 0 or poses.shape != (len(times), 7) or gripper.shape != times.shape:
            raise ValueError(
                f"expected times (N,), poses (N, 7), gripper_commands (N,) with N >= 1; got "
                f"{times.shape}, {poses.shape}, {gripper.shape}"
            )
        for name, array in (("times", times), ("poses", poses), ("gripper_commands", gripper)):
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    def __len__(self) -> int:
        return len(self.times)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.times[-1] - self.times[0])


def load_trajectory_csv(
    path: str | os.PathLike[str],
    *,
    gripper_width: bool = False,
    max_gripper_width: float = PANDA_MAX_GRIPPER_WIDTH,
    default_quat: ArrayLike = IDENTITY_QUAT,
) -> ImportedTrajectory:
    """Parse and validate the trajectory CSV at ``path``.

    ``default_quat`` (``xyzw``) is every sample's orientation when the file has no
    quaternion columns. With ``gripper_width=True`` the ``gripper`` column is a finger
    opening [m], mapped to ``1 - 2 * width / max_gripper_width`` clipped to [-1, 1].
    """
    default = _unit_default_quat(default_quat)
    if max_gripper_width <= 0.0:
        raise ValueError(f"max_gripper_width must be positive [m], got {max_gripper_width}")
    file = Path(path)
    header, rows = _read_rows(file)
    columns = _select_columns(file, header)
    values = _parse_values(file, header, rows, columns)
    lines = [line for line, _ in rows]
    times = values[:, 0]
    _check_increasing(file, times, lines)
    gripper = values[:, 4]
    if gripper_width:
        gripper = np.clip(1.0 - 2.0 * gripper / max_gripper_width, -1.0, 1.0)
    else:
        _check_commands(file, gripper, lines)
    quats = values[:, 5:9] if values.shape[1] == 9 else np.tile(default, (len(values), 1))
    poses = np.concatenate([values[:, 1:4], _normalised(file, quats, lines)], axis=1)
    return ImportedTrajectory(times=times, poses=poses, gripper_commands=gripper)


def _unit_default_quat(quat: ArrayLike) -> NDArray[np.float64]:
    values = np.asarray(quat, dtype=np.float64).reshape(-1)
    norm = float(np.linalg.norm(values)) if values.shape == (4,) else 0.0
    if not np.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"default_quat must be 4 finite values (xyzw), not zero; got {quat!r}")
    return values / norm


def _read_rows(file: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Return the header (names stripped, lower-case) and the non-blank data rows."""
    try:
        with open(file, newline="", encoding="utf-8-sig") as handle:
            reader = csv.reader(handle)
            nonblank = ((reader.line_num, row) for row in reader if any(f.strip() for f in row))
            rows = list(itertools.islice(nonblank, MAX_TRAJECTORY_ROWS + 2))  # header + 1 over
    except FileNotFoundError:
        raise TrajectoryImportError(f"trajectory file not found: {file}") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise TrajectoryImportError(f"cannot read trajectory file {file} as CSV: {exc}") from exc
    if not rows:
        raise TrajectoryImportError(
            f"{file} is empty; expected a header row with columns {', '.join(REQUIRED_COLUMNS)}"
        )
    if len(rows) > MAX_TRAJECTORY_ROWS + 1:
        raise TrajectoryImportError(
            f"{file} has more than {MAX_TRAJECTORY_ROWS} samples; a demo is resampled to the "
            "task's step budget (at most a few hundred steps), so downsample the file first"
        )
    (_, header), data = rows[0], rows[1:]
    return [name.strip().lower() for name in header], data


def _select_columns(file: Path, header: list[str]) -> list[int]:
    """Return the header indices of t, x, y, z, gripper (then qx, qy, qz, qw if present)."""
    for name in {*REQUIRED_COLUMNS, *QUAT_COLUMNS}:
        if header.count(name) > 1:
            raise TrajectoryImportError(f"{file}: column {name!r} appears more than once")
    found = ", ".join(header) or "none"
    missing = [name for name in REQUIRED_COLUMNS if name not in header]
    if missing:
        raise TrajectoryImportError(
            f"{file}: missing required column(s) {', '.join(missing)}; found columns: {found}"
        )
    quat_present = [name for name in QUAT_COLUMNS if name in header]
    if quat_present and len(quat_present) < len(QUAT_COLUMNS):
        absent = [name for name in QUAT_COLUMNS if name not in header]
        raise TrajectoryImportError(
            f"{file}: has quaternion column(s) {', '.join(quat_present)} but not "
            f"{', '.join(absent)}; give all of qx, qy, qz, qw or none"
        )
    names = [*REQUIRED_COLUMNS, *(QUAT_COLUMNS if quat_present else ())]
    return [header.index(name) for name in names]


def _parse_values(
    file: Path, header: list[str], rows: list[tuple[int, list[str]]], columns: list[int]
) -> NDArray[np.float64]:
    """Parse the selected columns of every row into an ``(N, len(columns))`` array."""
    if not rows:
        raise TrajectoryImportError(f"{file} has a header but no data rows")
    values = np.empty((len(rows), len(columns)))
    for i, (line, row) in enumerate(rows):
        if len(row) != len(header):
            raise TrajectoryImportError(
                f"{file}, line {line}: {len(row)} fields but the header has {len(header)} columns"
            )
        for j, column in enumerate(columns):
            values[i, j] = _number(file, line, header[column], row[column])
    return values


def _number(file: Path, line: int, column: str, text: str) -> float:
    try:
        value = float(text.strip())
    except ValueError:
        raise TrajectoryImportError(
            f"{file}, line {line}, column {column!r}: {text.strip()!r} is not a number"
        ) from None
    if not np.isfinite(value):
        raise TrajectoryImportError(
            f"{file}, line {line}, column {column!r}: value {text.strip()!r} is not finite"
        )
    return value


def _check_increasing(file: Path, times: NDArray[np.float64], lines: list[int]) -> None:
    bad = np.flatnonzero(np.diff(times) <= 0.0)
    if len(bad):
        i = int(bad[0])
        raise TrajectoryImportError(
            f"{file}, line {lines[i + 1]}, column 't': times must be strictly increasing, got "
            f"t={times[i + 1]:g} after t={times[i]:g} on line {lines[i]}"
        )


def _check_commands(file: Path, commands: NDArray[np.float64], lines: list[int]) -> None:
    bad = np.flatnonzero(np.abs(commands) > 1.0)
    if len(bad):
        i = int(bad[0])
        raise TrajectoryImportError(
            f"{file}, line {lines[i]}, column 'gripper': command {commands[i]:g} is outside "
            "[-1, 1] (-1 open, +1 closed); pass gripper_width=True if the column holds finger "
            "widths in metres"
        )


def _normalised(file: Path, quats: NDArray[np.float64], lines: list[int]) -> NDArray[Any]:
    norms = np.linalg.norm(quats, axis=1)
    bad = np.flatnonzero(norms < 1e-9)
    if len(bad):
        raise TrajectoryImportError(
            f"{file}, line {lines[int(bad[0])]}: quaternion (qx, qy, qz, qw) has zero norm"
        )
    return quats / norms[:, None]


def resample_to_steps(traj: ImportedTrajectory, n_steps: int) -> NDArray[np.float64]:
    """Rescale ``traj`` in time to ``n_steps`` actions ``(n_steps, 8)``: pos, quat xyzw, gripper.

    Step ``k`` samples normalised time ``k / (n_steps - 1)``, so the first and last poses
    are kept. Positions are interpolated linearly, orientations by slerp (quaternion signs
    kept continuous, starting from the first sample's), and gripper commands hold the
    value of the latest sample at or before that time (a step function, never blended).
    """
    if n_steps < 2:
        raise ValueError(f"n_steps must be at least 2 (first and last pose), got {n_steps}")
    if len(traj) == 1:
        row = np.concatenate([traj.poses[0], traj.gripper_commands[:1]])
        return np.tile(row, (n_steps, 1))
    u = (traj.times - traj.times[0]) / (traj.times[-1] - traj.times[0])
    s = np.linspace(0.0, 1.0, n_steps)
    positions = np.stack([np.interp(s, u, traj.poses[:, i]) for i in range(3)], axis=1)
    rotations = Slerp(u, Rotation.from_quat(traj.poses[:, 3:]))(s)
    quats = _sign_continuous(rotations.as_quat(), traj.poses[0, 3:])
    previous = np.clip(np.searchsorted(u, s, side="right") - 1, 0, len(traj) - 1)
    gripper = traj.gripper_commands[previous]
    return np.concatenate([positions, quats, gripper[:, None]], axis=1)


def _sign_continuous(quats: NDArray[Any], first: NDArray[Any]) -> NDArray[np.float64]:
    """Flip quaternion signs so each is in the hemisphere of the previous one."""
    out = np.array(quats, dtype=np.float64)
    previous = np.asarray(first, dtype=np.float64)
    for k in range(len(out)):
        if float(out[k] @ previous) < 0.0:
            out[k] = -out[k]
        previous = out[k]
    return out
