from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.perception.errors import PerceptionError
from demoforge.perception.evaluate import CUBE_SYMMETRY, pose_error
from demoforge.perception.registration.register import Registration
from demoforge.perception.track import PoseEstimate, TrackerConfig, choose

CONFIG = TrackerConfig()


def reg(fitness: float, yaw_deg: float) -> Registration:
    return Registration(
        Pose(np.zeros(3), Rotation.from_euler("z", yaw_deg, degrees=True)), fitness, 0.001
    )


def test_among_equally_good_fits_the_one_nearest_the_previous_wins() -> None:
    previous = Pose(np.zeros(3), Rotation.from_euler("z", 85, degrees=True))
    # a cube: 0 and 90 degrees fit about equally (partial views differ a little)
    for fits in ((0.95, 0.89), (0.999, 0.996)):  # misses 5% and 11%; an unhidden cube at rest
        chosen = choose([reg(fits[0], 0.0), reg(fits[1], 90.0)], previous, CONFIG)
        assert chosen is not None
        assert chosen.transform.rotation.as_euler("xyz", degrees=True)[2] == pytest.approx(90.0)


def test_a_clearly_better_fit_wins_over_continuity() -> None:
    previous = Pose(np.zeros(3), Rotation.from_euler("z", 85, degrees=True))
    chosen = choose([reg(0.95, 0.0), reg(0.6, 90.0)], previous, CONFIG)
    assert chosen is not None and chosen.fitness == 0.95
    # a mug: its handle makes the true turn fit almost perfectly, the body alone fits 90%
    chosen = choose([reg(0.999, 0.0), reg(0.9, 85.0)], previous, CONFIG)
    assert chosen is not None and chosen.fitness == 0.999


def test_the_object_position_not_the_transform_translation_measures_nearness() -> None:
    # a cube at c = (0.3, 0, 0) that slid 4 cm: the candidate that kept its rotation, and a
    # quarter-turned one whose translation happens to equal the previous transform's
    centre = np.array([0.3, 0.0, 0.0])
    previous = Pose(np.zeros(3), Rotation.identity())
    quarter = Rotation.from_euler("z", 90, degrees=True)
    kept = Registration(Pose(np.array([0.04, 0.0, 0.0]), Rotation.identity()), 0.9, 0.001)
    turned = Registration(Pose(np.zeros(3), quarter), 0.9, 0.001)
    assert np.linalg.norm(turned.transform.position - previous.position) < 0.04  # the trap
    assert choose([turned, kept], previous, CONFIG, centre) is kept


def test_a_candidate_that_tips_the_object_over_is_dropped() -> None:
    previous = Pose(np.zeros(3), Rotation.from_euler("z", 20, degrees=True))
    # a cube's side-down solution fits a little better than the upright one
    on_its_side = Registration(
        Pose(np.zeros(3), Rotation.from_euler("x", 90, degrees=True) * previous.rotation),
        0.95,
        0.001,
    )
    upright = reg(0.6, 25.0)
    assert choose([on_its_side, upright], previous, CONFIG) is upright
    assert choose([on_its_side], previous, CONFIG) is None  # no pose rather than a tumble
    tipped = Pose(np.zeros(3), Rotation.from_euler("y", 10, degrees=True) * previous.rotation)
    slight = Registration(tipped, 0.95, 0.001)  # a mug tipping a little: plausible
    assert choose([slight, upright], previous, CONFIG) is slight


def test_a_large_turn_is_believed_only_from_a_good_fit() -> None:
    previous = Pose(np.zeros(3), Rotation.identity())
    # a cube half hidden by the gripper: a quarter turn fits as loosely as anything else
    assert choose([reg(0.45, 90.0), reg(0.40, 180.0)], previous, CONFIG) is None
    loose_but_near = reg(0.40, 5.0)
    assert choose([reg(0.45, 90.0), loose_but_near], previous, CONFIG) is loose_but_near
    well_fitting_turn = reg(CONFIG.jump_fitness + 0.05, 60.0)  # e.g. turned by the gripper
    assert choose([well_fitting_turn, reg(0.3, 0.0)], previous, CONFIG) is well_fitting_turn


def test_without_a_previous_pose_the_best_fit_wins() -> None:
    chosen = choose([reg(0.7, 0.0), reg(0.9, 45.0)], None, CONFIG)
    assert chosen is not None and chosen.fitness == 0.9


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
