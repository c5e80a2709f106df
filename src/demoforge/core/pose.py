"""A rigid pose in the world frame, built and read through explicit converters.

Like scipy's ``Rotation``, a ``Pose`` is made with ``from_*`` constructors and read with
``as_*`` methods; the quaternion order is always stated (``xyzw`` inside demoforge, scipy's
order; ``scalar_first=True`` gives MuJoCo's ``wxyz``). Positions are in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

STORABLE_ATTEMPTS = 64  # normalisations tried by Pose.storable (a fixed point takes 1 to 12)


@dataclass(frozen=True, eq=False)
class Pose:
    """Position ``[m]`` (3,) and orientation of a frame, expressed in the world frame."""

    position: NDArray[np.float64]
    rotation: Rotation = field(repr=False)

    def __post_init__(self) -> None:
        position = np.asarray(self.position, dtype=np.float64).reshape(-1)
        if position.shape != (3,):
            raise ValueError(f"Pose position must have 3 elements, got shape {position.shape}")
        if not np.all(np.isfinite(position)):
            raise ValueError(f"Pose position must be finite, got {position}")
        if not self.rotation.single:
            raise ValueError("Pose rotation must be a single rotation, not a stack")
        position.setflags(write=False)
        object.__setattr__(self, "position", position)

    # -- constructors -------------------------------------------------------------------
    @classmethod
    def identity(cls) -> Pose:
        """The world frame itself."""
        return cls(np.zeros(3), Rotation.identity())

    @classmethod
    def from_position(cls, position: ArrayLike) -> Pose:
        """A pose at ``position`` [m] with the world's orientation."""
        return cls(np.asarray(position, dtype=np.float64), Rotation.identity())

    @classmethod
    def from_pos_quat(cls, pos_quat: ArrayLike, *, scalar_first: bool = False) -> Pose:
        """From a 7-vector ``(x, y, z, qx, qy, qz, qw)`` (or ``qw`` first if ``scalar_first``)."""
        values = np.asarray(pos_quat, dtype=np.float64).reshape(-1)
        if values.shape != (7,):
            raise ValueError(f"expected 7 values (position + quaternion), got {values.shape}")
        quat = values[3:]
        if not np.all(np.isfinite(quat)) or np.linalg.norm(quat) < 1e-9:
            raise ValueError(f"quaternion must be finite and non-zero, got {quat}")
        return cls(values[:3], Rotation.from_quat(quat, scalar_first=scalar_first))

    @classmethod
    def from_matrix(cls, matrix: ArrayLike) -> Pose:
        """From a 4x4 homogeneous transform (frame to world)."""
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape != (4, 4):
            raise ValueError(f"expected a 4x4 homogeneous matrix, got shape {m.shape}")
        if not np.all(np.isfinite(m)):
            raise ValueError("homogeneous matrix must be finite")
        if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=1e-6):
            raise ValueError(f"last row of a homogeneous matrix must be [0 0 0 1], got {m[3]}")
        return cls(m[:3, 3], Rotation.from_matrix(m[:3, :3]))

    # -- readers --------------------------------------------------------------------------
    def as_quat(self, *, scalar_first: bool = False) -> NDArray[np.float64]:
        """Unit quaternion with non-negative scalar part, ``xyzw`` unless ``scalar_first``."""
        return np.asarray(self.rotation.as_quat(canonical=True, scalar_first=scalar_first))

    def as_pos_quat(self, *, scalar_first: bool = False) -> NDArray[np.float64]:
        """The 7-vector ``(x, y, z, qx, qy, qz, qw)``."""
        return np.concatenate([self.position, self.as_quat(scalar_first=scalar_first)])

    def storable(self) -> Pose:
        """The same pose, its quaternion moved by at most a few ulp to one that reads back as is.

        ``from_pos_quat`` normalises, and a unit quaternion normalised again can change in its
        last bit (a third of random rotations do). A simulator set from a stored pose then starts
        an ulp away from the run that stored it, and contact can grow that into a different
        outcome. The quaternion returned is a fixed point of ``from_pos_quat(...).as_quat()``,
        so ``Pose.from_pos_quat(p.as_pos_quat())`` is ``p`` to the bit.
        """
        quat = self.as_quat()
        for attempt in range(STORABLE_ATTEMPTS):
            again = Rotation.from_quat(quat).as_quat(canonical=True)
            if np.array_equal(again, quat):
                return Pose(self.position, Rotation.from_quat(quat))
            quat = again
            if attempt % 4 == 3:  # caught in a cycle: step the largest component by an ulp
                i = int(np.argmax(np.abs(quat)))
                quat[i] = np.nextafter(quat[i], 0.0)
        raise ArithmeticError(f"no storable quaternion found near {self.as_quat()}")

    def as_matrix(self) -> NDArray[np.float64]:
        """4x4 homogeneous transform (frame to world)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.as_matrix()
        m[:3, 3] = self.position
        return m

    # -- group operations -----------------------------------------------------------------
    def __matmul__(self, other: Pose) -> Pose:
        """Compose: ``(a @ b)`` maps b's frame through a (``T_a T_b``)."""
        # scipy's apply rejects read-only arrays, hence the copies.
        moved = self.rotation.apply(np.array(other.position))
        return Pose(self.position + moved, self.rotation * other.rotation)

    def inv(self) -> Pose:
        """The inverse transform."""
        inverse = self.rotation.inv()
        return Pose(-inverse.apply(np.array(self.position)), inverse)

    def transform_points(self, points: ArrayLike) -> NDArray[np.float64]:
        """Map points ``(n, 3)`` or ``(3,)`` from this frame to the world frame."""
        return np.asarray(self.rotation.apply(np.array(points, dtype=np.float64)) + self.position)

    def isclose(self, other: Pose, *, atol_m: float = 1e-9, atol_rad: float = 1e-9) -> bool:
        """Both the positions and the orientations agree within tolerance."""
        angle = (self.rotation.inv() * other.rotation).magnitude()
        return bool(np.linalg.norm(self.position - other.position) <= atol_m and angle <= atol_rad)
