"""Object poses over an episode from per-frame point clouds (paper §III-F).

The first frame in which an object has a usable cloud defines its *reference*: that cloud,
with pose ``P_ref`` = (cloud centre, rotation 0). In every later frame the object's pose is
``T_ref→obs · P_ref``, with ``T_ref→obs`` the registration of the reference cloud onto the
observed one.

Consistency: a symmetric object (a cube) fits equally well under several transforms, and
global registration may return any of them. Each frame therefore refines several candidates
with ICP (the global result; the previous frame's transform; the previous rotation moved
onto the cloud's centre and turned about the vertical by evenly spaced yaws) and
:func:`choose` keeps, among the believable ones that fit about as well as the best, the one
nearest the previous transform. "About as well" is a ratio of misfits (1 - fitness): a
partly seen cube's symmetric solutions miss 5% and 11% of its cloud as its visible faces
change (the same evidence), while a mug turned wrong misses 10% against 0.1% for its true
pose (its handle: clear evidence). Misfits below ``tie_floor`` are all ties (a cube at
rest fits 99.6% and 99.9% in two of its solutions), and a tie also needs the fitnesses
within ``tie_gap``. Believable (:func:`believable`): the object does not tip by more than
``max_tilt_step`` between frames (a cube's side-down solutions fit as well as the upright
one), and turns by more than ``max_turn_step`` only on a good fit (a cube half hidden by the
gripper fits a quarter turn as loosely as its real pose). A frame where only unbelievable
candidates fit gets no pose rather than a flipped one; the benchmark counts the flips.

Every frame an object cannot be posed in gets a :class:`PoseFailure` saying why; the other
objects are posed all the same.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.perception.errors import PerceptionError
from demoforge.perception.registration.register import Registration, RegistrationConfig, register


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
    reference cloud that must land on the observation; ``tie_ratio``: candidates whose misfit
    (1 - fitness) is at most this many times the best's, plus ``tie_floor``, count as
    equally good, and the one
    nearest the previous transform wins, if their fitness is also within ``tie_gap`` of the
    best's; ``tie_distance`` [m] weighs translation against rotation [rad] there.
    ``yaw_starts``: ICP also starts from the previous rotation turned about the vertical by
    this many evenly spaced yaws (1: only the previous rotation itself). Between consecutive
    posed frames an object may tip by at most ``max_tilt_step`` [rad], and turn by more than
    ``max_turn_step`` [rad] only with a fitness of ``jump_fitness`` (see :func:`believable`).
    Candidates within ``solution_spread`` [rad] of each other are one solution.
    """

    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    min_points: int = 30
    min_fitness: float = 0.3
    tie_ratio: float = 3.0
    tie_floor: float = 0.02
    tie_gap: float = 0.15
    tie_distance: float = 0.02
    yaw_starts: int = 8
    max_tilt_step: float = math.radians(45.0)
    max_turn_step: float = math.radians(45.0)
    jump_fitness: float = 0.7
    solution_spread: float = math.radians(20.0)

    def __post_init__(self) -> None:
        if self.min_points < 3:
            raise PerceptionError(f"min_points must be >= 3, got {self.min_points}")
        if not 0.0 <= self.min_fitness <= 1.0 or not 0.0 <= self.jump_fitness <= 1.0:
            raise PerceptionError(
                f"min_fitness and jump_fitness must lie in [0, 1], got {self.min_fitness} "
                f"and {self.jump_fitness}"
            )
        if self.tie_ratio < 1.0:
            raise PerceptionError(f"tie_ratio must be >= 1, got {self.tie_ratio}")


def transform_distance(a: Pose, b: Pose, centre: NDArray[np.float64], tie_distance: float) -> float:
    """Rotation angle [rad] between ``a`` and ``b`` plus their gap at ``centre`` / ``tie_distance``.

    The gap is between where the two carry ``centre`` (the reference cloud's centre, i.e.
    the object's position), not between their translations: the translation of a transform
    turned about a point away from the origin moves with the turn, so comparing translations
    could rank a quarter-turned candidate nearer than the one that kept the rotation.
    """
    angle = float((a.rotation.inv() * b.rotation).magnitude())
    gap = np.linalg.norm(a.transform_points(centre) - b.transform_points(centre))
    return angle + float(gap) / tie_distance


def tilt(change: Rotation) -> float:
    """How far the world-frame rotation ``change`` tips the vertical [rad]."""
    up = change.apply([0.0, 0.0, 1.0])
    return float(np.arccos(np.clip(up[2], -1.0, 1.0)))


def believable(candidate: Registration, previous: Pose, config: TrackerConfig) -> bool:
    """Whether ``candidate`` is a motion the object can have made since ``previous``.

    It may not tip the object by more than ``max_tilt_step``, and it may turn it by more
    than ``max_turn_step`` only when it fits well (fitness >= ``jump_fitness``).
    """
    change = candidate.transform.rotation * previous.rotation.inv()
    if tilt(change) > config.max_tilt_step:
        return False
    return bool(
        change.magnitude() <= config.max_turn_step or candidate.fitness >= config.jump_fitness
    )


def choose(
    candidates: Sequence[Registration],
    previous: Pose | None,
    config: TrackerConfig,
    centre: NDArray[np.float64] | None = None,
) -> Registration | None:
    """The candidate to keep, given the previous transform (``centre``: the reference's).

    Only :func:`believable` candidates count: an object on a table or in a gripper does not
    tumble between frames, yet a cube's side-down solutions fit its cloud about as well as
    the upright one; and a partly hidden object fits a wrong turn as loosely as the right
    one. Among those that fit (``min_fitness``) and tie with the best (``tie_*``), the
    one nearest ``previous`` (:func:`transform_distance`) picks the solution, and the
    best-fitting candidate within ``solution_spread`` of it is kept. None when no believable
    candidate fits. Without a previous transform, the best-fitting candidate (lowest RMSE on
    ties).
    """
    if not candidates:
        raise ValueError("choose needs at least one candidate")
    pool = [
        c
        for c in candidates
        if c.fitness >= config.min_fitness and (previous is None or believable(c, previous, config))
    ]
    if not pool:
        return None
    best = max(c.fitness for c in pool)
    good = [
        c
        for c in pool
        if 1.0 - c.fitness <= config.tie_ratio * (1.0 - best) + config.tie_floor
        and c.fitness >= best - config.tie_gap
    ]
    if previous is None:
        return min(good, key=lambda c: (-c.fitness, c.rmse))
    at = np.zeros(3) if centre is None else centre
    nearest = min(
        good, key=lambda c: transform_distance(c.transform, previous, at, config.tie_distance)
    )
    # ICP from several starts ends near one solution several times: of those, the best fit
    # (the one nearest the previous transform is biased towards no motion)
    same = [c for c in pool if _angle(c.transform, nearest.transform) <= config.solution_spread]
    return min(same, key=lambda c: (-c.fitness, c.rmse))


def _angle(a: Pose, b: Pose) -> float:
    return float((a.rotation.inv() * b.rotation).magnitude())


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
        candidates = register(
            self.reference, cloud, self.config.registration, self.rng, starts=starts
        )
        chosen = choose(candidates, self.previous, self.config, self.reference_pose.position)
        if chosen is None:
            return self._no_fit(frame, candidates)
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

    def _no_fit(self, frame: int, candidates: Sequence[Registration]) -> PoseFailure:
        """Why no candidate was chosen: none fits, or those that fit are not believable."""
        best = max(candidates, key=lambda c: c.fitness)
        if best.fitness < self.config.min_fitness:
            why = (
                f"the best registration places {100 * best.fitness:.0f}% of the reference "
                f"cloud on the observation, expected at least "
                f"{100 * self.config.min_fitness:.0f}% (is the mask right?)"
            )
        else:
            assert self.previous is not None
            change = best.transform.rotation * self.previous.rotation.inv()
            why = (
                f"every registration that fits turns or tips it too far since its last pose "
                f"(the best, {100 * best.fitness:.0f}%, turns it "
                f"{math.degrees(change.magnitude()):.0f} deg); is it partly hidden?"
            )
        return PoseFailure(
            self.name,
            frame,
            FailureReason.REGISTRATION_FAILED,
            f"{self.name!r} in frame {frame}: {why}",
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
