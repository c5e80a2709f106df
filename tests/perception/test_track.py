from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.perception.errors import PerceptionError
from demoforge.perception.evaluate import CUBE_SYMMETRY, pose_error
from demoforge.perception.register import Registration
from demoforge.perception.track import PoseEstimate, TrackerConfig, choose

CONFIG = TrackerConfig()


def reg(fitness: float, yaw_deg: float) -> Registration:
    return Registration(
        Pose(np.zeros(3), Rotation.from_euler("z", yaw_deg, degrees=True)), fitness, 0.001
    )


def test_among_equally_good_fits_the_one_nearest_the_previous_wins() -> None:
    previous = Pose(np.zeros(3), Rotation.from_euler("z", 85, degrees=True))
    # a cube: 0 and 90 degrees fit about equally (partial views differ a little)
    chosen = choose([reg(0.95, 0.0), reg(0.95 - 0.8 * CONFIG.tie_fitness, 90.0)], previous, CONFIG)
    assert chosen.transform.rotation.as_euler("xyz", degrees=True)[2] == pytest.approx(90.0)


def test_a_clearly_better_fit_wins_over_continuity() -> None:
    previous = Pose(np.zeros(3), Rotation.from_euler("z", 85, degrees=True))
    chosen = choose([reg(0.95, 0.0), reg(0.6, 90.0)], previous, CONFIG)
    assert chosen.fitness == 0.95


def test_without_a_previous_pose_the_best_fit_wins() -> None:
    assert choose([reg(0.7, 0.0), reg(0.9, 45.0)], None, CONFIG).fitness == 0.9


def test_cube_errors_are_taken_modulo_its_symmetries() -> None:
    centre = np.array([0.01, 0.0, 0.02])
    truth_ref = Pose(np.array([0.1, 0.0, 0.02]), Rotation.identity())
    truth_now = Pose(np.array([0.2, 0.1, 0.02]), Rotation.from_euler("z", 30, degrees=True))
    quarter = Pose(np.zeros(3), Rotation.from_euler("z", 90, degrees=True))
    motion = truth_now @ quarter @ truth_ref.inv()  # the same cube, a quarter turn further
    estimate = PoseEstimate("cube", 1, motion @ Pose.from_position(centre), motion, 1, 0, 100, 0)
    error = pose_error(estimate, truth_ref, truth_now, centre, CUBE_SYMMETRY)
    assert error.rotation == pytest.approx(0.0, abs=1e-9)
    assert error.position == pytest.approx(0.0, abs=1e-9)
    plain = pose_error(estimate, truth_ref, truth_now, centre)
    assert np.degrees(plain.rotation) == pytest.approx(90.0)


def test_tracker_settings_are_checked() -> None:
    with pytest.raises(PerceptionError, match="min_points must be >= 3, got 1"):
        TrackerConfig(min_points=1)
