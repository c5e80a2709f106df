"""Object poses over an episode from per-frame point clouds (paper §III-F).

The first frame in which an object has a usable cloud defines its *reference*: that cloud,
with pose ``P_ref`` = (cloud centre, rotation 0). In every later frame the object's pose is
``T_ref→obs · P_ref``, with ``T_ref→obs`` the registration of the reference cloud onto the
observed one.

Consistency: a symmetric object (a cube) fits equally well under several transforms, and
global registration may return any of them. Each frame therefore refines several candidates
with ICP (the global result; the previous frame's transform; the previous rotation moved
onto the cloud's centre and turned about the vertical by evenly spaced yaws) and
:func:`choose` keeps, among those that fit within ``tie_fitness`` of the best, the one
nearest the previous transform. Partial views make symmetric solutions fit a little
differently, so a cube can still switch solution when one fits clearly better; the
benchmark counts these flips.

Every frame an object cannot be posed in gets a :class:`PoseFailure` saying why; the other
objects are posed all the same.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.perception.errors import PerceptionError
from demoforge.perception.register import Registration, RegistrationConfig, register


class FailureReason(StrEnum):
    """Why an object has no pose in a frame."""

    NOT_DETECTED = "not_detected"  # no camera found the object
    EMPTY_MASK = "empty_mask"  # found, but its masks cover no pixel
    NO_DEPTH = "no_depth"  # masked pixels, none with a valid depth
    TOO_FEW_POINTS = "too_few_points"  # a cloud too small to register
    REGISTRATION_FAILED = "registration_failed"  # no candidate fits the reference well enough


@dataclass(frozen=True)
class PoseFailure:
    """No pose for ``object`` in frame ``frame``: the reason and a message saying what to do."""

    object: str
    frame: int
    reason: FailureReason
    message: str


@dataclass(frozen=True, eq=False)
class PoseEstimate:
    """The pose of ``object`` in frame ``frame`` (world frame) and the registration behind it.

    ``transform`` is ``T_ref→obs``; ``fitness`` and ``rmse`` [m] are those of the chosen
    registration (1 and 0 in the reference frame); ``points`` is the observed cloud's size.
    """

    object: str
    frame: int
    pose: Pose
    transform: Pose
    fitness: float
    rmse: float
    points: int
    reference_frame: int


PoseResult = PoseEstimate | PoseFailure


@dataclass(frozen=True)
class TrackerConfig:
    """When a cloud is usable and when a registration is accepted.

    ``min_points``: smallest cloud to register; ``min_fitness``: smallest fraction of the
    reference cloud that must land on the observation; ``tie_fitness``: candidates within
    this fitness of the best count as equally good, and the one nearest the previous
    transform wins; ``tie_distance`` [m] weighs translation against rotation [rad] there.
    ``yaw_starts``: ICP also starts from the previous rotation turned about the vertical by
    this many evenly spaced yaws (1: only the previous rotation itself).
    """

    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    min_points: int = 30
    min_fitness: float = 0.3
    tie_fitness: float = 0.05
    tie_distance: float = 0.02
    yaw_starts: int = 8

    def __post_init__(self) -> None:
        if self.min_points < 3:
            raise PerceptionError(f"min_points must be >= 3, got {self.min_points}")
        if not 0.0 <= self.min_fitness <= 1.0 or not 0.0 <= self.tie_fitness <= 1.0:
            raise PerceptionError(
                f"min_fitness and tie_fitness must lie in [0, 1], got {self.min_fitness} "
                f"and {self.tie_fitness}"
            )


def transform_distance(a: Pose, b: Pose, tie_distance: float) -> float:
    """Rotation angle [rad] between ``a`` and ``b`` plus translation gap / ``tie_distance``."""
    angle = float((a.rotation.inv() * b.rotation).magnitude())
    return angle + float(np.linalg.norm(a.position - b.position)) / tie_distance


def choose(
    candidates: Sequence[Registration], previous: Pose | None, config: TrackerConfig
) -> Registration:
    """Among the candidates that fit within ``tie_fitness`` of the best, the nearest ``previous``.

    Without a previous transform, the best-fitting candidate (lowest RMSE on ties).
    """
    if not candidates:
        raise ValueError("choose needs at least one candidate")
    best = max(c.fitness for c in candidates)
    good = [c for c in candidates if c.fitness >= best - config.tie_fitness]
    if previous is None:
        return min(good, key=lambda c: (-c.fitness, c.rmse))
    return min(good, key=lambda c: transform_distance(c.transform, previous, config.tie_distance))


class ObjectTracker:
    """One object's reference cloud and last transform; :meth:`update` poses it in a frame."""

    def __init__(self, name: str, config: TrackerConfig, rng: np.random.Generator) -> None:
        self.name = name
        self.config = config
        self.rng = rng
        self.reference: NDArray[np.float64] | None = None
        self.reference_pose: Pose | None = None
        self.reference_frame = -1
        self.previous: Pose | None = None

    def update(self, frame: int, cloud: NDArray[np.float64]) -> PoseResult:
        """The object's pose from its world-frame cloud ``(n, 3)`` in ``frame``."""
        if len(cloud) < self.config.min_points:
            return PoseFailure(
                self.name,
                frame,
                FailureReason.TOO_FEW_POINTS,
                f"{self.name!r} has {len(cloud)} points in frame {frame}, needs at least "
                f"{self.config.min_points}; is it occluded or too far from the cameras?",
            )
        if self.reference is None or self.reference_pose is None:
            return self._set_reference(frame, cloud)
        starts = self._starts(cloud)
        chosen = choose(
            register(self.reference, cloud, self.config.registration, self.rng, starts=starts),
            self.previous,
            self.config,
        )
        if chosen.fitness < self.config.min_fitness:
            return PoseFailure(
                self.name,
                frame,
                FailureReason.REGISTRATION_FAILED,
                f"{self.name!r} in frame {frame}: the best registration places "
                f"{100 * chosen.fitness:.0f}% of the reference cloud on the observation, "
                f"expected at least {100 * self.config.min_fitness:.0f}% (is the mask right?)",
            )
        self.previous = chosen.transform
        return PoseEstimate(
            self.name,
            frame,
            chosen.transform @ self.reference_pose,
            chosen.transform,
            chosen.fitness,
            chosen.rmse,
            len(cloud),
            self.reference_frame,
        )

    def _set_reference(self, frame: int, cloud: NDArray[np.float64]) -> PoseEstimate:
        self.reference = np.array(cloud, copy=True)
        self.reference_pose = Pose.from_position(cloud.mean(axis=0))
        self.reference_frame = frame
        self.previous = Pose.identity()
        return PoseEstimate(
            self.name, frame, self.reference_pose, Pose.identity(), 1.0, 0.0, len(cloud), frame
        )

    def _starts(self, cloud: NDArray[np.float64]) -> tuple[Pose, ...]:
        """ICP starts: the previous transform, and yawed copies of it on the cloud's centre.

        The copies are the previous rotation moved onto the cloud's centre and turned about
        the vertical by each of ``yaw_starts`` yaws (objects on a table turn about z).
        """
        assert self.previous is not None and self.reference is not None
        centre = cloud.mean(axis=0)
        moved_centre = self.previous.transform_points(self.reference.mean(axis=0))
        shifted = Pose.from_position(centre - moved_centre) @ self.previous
        to_centre, from_centre = Pose.from_position(centre), Pose.from_position(-centre)
        turns = [
            to_centre @ Pose(np.zeros(3), Rotation.from_euler("z", yaw, degrees=True)) @ from_centre
            for yaw in np.arange(self.config.yaw_starts) * 360.0 / max(self.config.yaw_starts, 1)
        ]
        return (self.previous, *(turn @ shifted for turn in turns))
