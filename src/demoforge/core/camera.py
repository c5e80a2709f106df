"""A camera placed by where it stands and what it looks at, for views a task does not name."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

CAMERA_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")  # it names a dataset key and folders
MAX_IMAGE_SIDE = 1024  # [px] a frame is kept per step: 1024 x 1024 is 3 MB of it already


def check_image_size(width: int, height: int) -> None:
    """Raise ValueError unless both sides are whole pixels in ``1..MAX_IMAGE_SIDE``."""
    for side, value in (("width", width), ("height", height)):
        if not 1 <= value <= MAX_IMAGE_SIDE:
            raise ValueError(f"image {side} must be 1 to {MAX_IMAGE_SIDE} px, got {value}")


@dataclass(frozen=True)
class CameraView:
    """A pinhole camera at ``eye`` looking at ``target`` (world frame, m), world z up.

    ``fov`` is the vertical field of view in degrees; images are ``width`` x ``height`` px.
    """

    name: str
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fov: float = 60.0
    width: int = 128
    height: int = 128

    def __post_init__(self) -> None:
        if not CAMERA_NAME.fullmatch(self.name):
            raise ValueError(
                f"camera name {self.name!r} must be letters, digits, '_' or '-' (at most 64)"
            )
        eye, target = np.asarray(self.eye, float), np.asarray(self.target, float)
        if eye.shape != (3,) or target.shape != (3,):
            raise ValueError("a camera's eye and target are 3 values each (x, y, z in m)")
        if not np.all(np.isfinite([*eye, *target, self.fov])):
            raise ValueError(f"camera {self.name!r}: eye, target and fov must be finite")
        if np.linalg.norm(target - eye) < 1e-6:
            raise ValueError(f"camera {self.name!r}: eye and target are the same point")
        if abs(np.cross(target - eye, [0.0, 0.0, 1.0])).max() < 1e-9:
            raise ValueError(f"camera {self.name!r} looks straight up or down; tilt it a little")
        if not 1.0 <= self.fov <= 170.0:
            raise ValueError(f"camera {self.name!r}: fov must be 1 to 170 degrees, got {self.fov}")
        check_image_size(self.width, self.height)

    @classmethod
    def parse(cls, name: str, pose: str, *, fov: float, width: int, height: int) -> CameraView:
        """From ``"EX,EY,EZ,TX,TY,TZ"``: the eye's and the target's coordinates [m]."""
        try:
            values = [float(v) for v in pose.split(",")]
        except ValueError:
            values = []
        if len(values) != 6:
            raise ValueError(
                f"a camera pose is 6 numbers EX,EY,EZ,TX,TY,TZ (eye, then target, in m); "
                f"got {pose!r}"
            )
        ex, ey, ez, tx, ty, tz = values
        return cls(name, (ex, ey, ez), (tx, ty, tz), fov, width, height)

    def rotation(self) -> Rotation:
        """The camera frame in the world: x right, y up, looking along -z (OpenGL, MuJoCo)."""
        from scipy.spatial.transform import Rotation  # not at import: the CLI reads this module

        back = np.asarray(self.eye, float) - np.asarray(self.target, float)
        z = back / np.linalg.norm(back)
        x = np.cross([0.0, 0.0, 1.0], z)
        x /= np.linalg.norm(x)
        matrix: NDArray[np.float64] = np.column_stack([x, np.cross(z, x), z])
        return Rotation.from_matrix(matrix)
