"""Pose error of perception against a simulator's ground truth, modulo object symmetry.

Perception reports ``T_ref→obs`` per frame. The truth of that transform is the object's
motion since the reference frame, ``M_t = P_t · P_ref⁻¹`` (``P`` the simulator's body
poses); for an object with symmetry rotations ``S`` (in its body frame) every
``P_t · S · P_ref⁻¹`` is as true. The rotation error is the angle between the estimate and
the nearest true transform; the position error is the distance between where the two carry
the reference cloud's centre, i.e. between the reported position and the true position of
the point perception tracks. A cube's group is the 24 rotations of the octahedral group;
an object without symmetry has the identity only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.perception.track import PoseEstimate, PoseResult

CUBE_SYMMETRY = Rotation.create_group("O")
NO_SYMMETRY = Rotation.identity(1)


@dataclass(frozen=True)
class PoseError:
    """Error of one estimate: position [m], rotation [rad]."""

    frame: int
    position: float
    rotation: float


def pose_error(
    estimate: PoseEstimate,
    truth_ref: Pose,
    truth_now: Pose,
    reference_centre: np.ndarray,
    symmetry: Rotation = NO_SYMMETRY,
) -> PoseError:
    """The error of ``estimate`` (see the module docstring)."""
    best: PoseError | None = None
    for s in symmetry:
        true_motion = truth_now @ Pose(np.zeros(3), s) @ truth_ref.inv()
        angle = float((estimate.transform.rotation.inv() * true_motion.rotation).magnitude())
        gap = np.linalg.norm(
            estimate.transform.transform_points(reference_centre)
            - true_motion.transform_points(reference_centre)
        )
        if best is None or angle < best.rotation:
            best = PoseError(estimate.frame, float(gap), angle)
    assert best is not None
    return best


def _posed(results: Sequence[PoseResult]) -> list[tuple[int, PoseEstimate]]:
    return [(i, r) for i, r in enumerate(results) if isinstance(r, PoseEstimate)]


def episode_errors(
    results: Sequence[PoseResult], truth: Sequence[Pose], symmetry: Rotation = NO_SYMMETRY
) -> list[PoseError]:
    """Errors of every posed frame after the reference frame (``truth[i]`` is ``results[i]``'s)."""
    posed = _posed(results)
    if not posed:
        return []
    ref_index, ref = posed[0]
    centre = ref.pose.position
    return [pose_error(e, truth[ref_index], truth[i], centre, symmetry) for i, e in posed[1:]]


def flips(results: Sequence[PoseResult], truth: Sequence[Pose], threshold: float) -> int:
    """How often the estimated rotation jumps between symmetric solutions.

    Counts the posed frames whose rotation changed by more than ``threshold`` [rad] beyond
    the truth's own change since the previous posed frame.
    """
    posed = _posed(results)
    count = 0
    for (i, a), (j, b) in zip(posed, posed[1:], strict=False):
        seen = (a.transform.rotation.inv() * b.transform.rotation).magnitude()
        true = (truth[i].rotation.inv() * truth[j].rotation).magnitude()
        count += int(seen - true > threshold)
    return count
