"""Load a scene's initial object poses from a JSON file, checked against the task.

Format (positions [m] in the world frame, quaternions ``xyzw``, identity when omitted)::

    {"objects": {"cube": [x, y, z], "target": [x, y, z, qx, qy, qz, qw]}}

Every problem is a :class:`~demoforge.errors.SceneError` naming the file and the object.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from demoforge.core.pose import Pose
from demoforge.errors import SceneError
from demoforge.text import did_you_mean

_FORMAT = '{"objects": {NAME: [x, y, z] or [x, y, z, qx, qy, qz, qw]}}'


def load_scene_objects(
    path: str | os.PathLike[str], required_names: Sequence[str], *, subset: bool = False
) -> dict[str, Pose]:
    """Read the object poses at ``path``; the file must name exactly ``required_names``.

    Returns the poses in the order of ``required_names``. With ``subset`` the file may leave
    some of them out (it still names no other object).
    """
    file = Path(path)
    objects = _read_objects(file)
    required = list(dict.fromkeys(required_names))
    expected = ", ".join(required) or "(none)"
    for name in objects:
        if name not in required:
            hint = did_you_mean(name, required, " ({})")
            raise SceneError(
                f"{file}: unknown object {name!r}{hint}; the task's objects are: {expected}"
            )
    missing = [name for name in required if name not in objects]
    if subset:
        return {name: _pose(file, name, objects[name]) for name in required if name in objects}
    if missing:
        raise SceneError(
            f"{file}: missing object(s) {', '.join(map(repr, missing))}; the task needs: {expected}"
        )
    return {name: _pose(file, name, objects[name]) for name in required}


def _read_objects(file: Path) -> dict[str, Any]:
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"scene file not found: {file}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"cannot read scene file {file}: {exc}") from exc
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneError(
            f"{file} is not valid JSON (line {exc.lineno}, column {exc.colno}): {exc.msg}"
        ) from None
    objects = raw.get("objects") if isinstance(raw, dict) else None
    if not isinstance(objects, dict):
        raise SceneError(f'{file} has no "objects" mapping; expected {_FORMAT}')
    return objects


def _pose(file: Path, name: str, value: Any) -> Pose:
    where = f"{file}: object {name!r}"
    if not isinstance(value, list) or len(value) not in (3, 7):
        size = f"{len(value)} values" if isinstance(value, list) else type(value).__name__
        raise SceneError(f"{where} must be [x, y, z] or [x, y, z, qx, qy, qz, qw], got {size}")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
        raise SceneError(f"{where}: every value must be a number, got {value}")
    if not all(math.isfinite(v) for v in value):
        raise SceneError(f"{where}: values must be finite, got {value}")
    if len(value) == 3:
        return Pose.from_position(value)
    if math.hypot(*value[3:]) < 1e-9:
        raise SceneError(f"{where}: quaternion (qx, qy, qz, qw) has zero norm")
    return Pose.from_pos_quat(value)
