"""LLM-facing units: millimetres, degrees, rotations relative to home; round trips."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from demoforge.core.pose import Pose
from demoforge.geometry.llm_units import (
    EULER_SEQ,
    LLMPose,
    format_llm_pose,
    llm_array_to_pose_array,
    llm_to_pose,
    pose_array_to_llm,
    pose_to_llm,
)

from .strategies import FAST, angle_between, points, pose_arrays, rotations

homes = st.one_of(st.none(), rotations)
seqs = st.sampled_from(["xyz", "zyx", "XYZ", "ZYX", "xyx"])


@FAST
@given(position=points, rotation=rotations, home=homes, seq=seqs)
@example(  # CI's hypothesis found this: 90 degrees pitch, 1e-7 rad from gimbal lock
    position=np.zeros(3),
    rotation=Rotation.from_quat([0.0, 0.75, 5.960464477539063e-08, 0.75]),
    home=None,
    seq="xyz",
)
def test_pose_round_trips_through_llm_units(position, rotation, home, seq):
    pose = Pose(position, rotation)
    llm = pose_to_llm(pose, home, seq=seq)
    np.testing.assert_allclose(llm.position_mm, position * 1000.0, rtol=1e-15)
    assert llm.seq == seq
    # 5e-7 rad: scipy takes a middle angle within 1e-7 rad of its singular value (gimbal lock)
    # as locked and sets the third angle to zero, which turns the rotation by up to about twice
    # that (hypothesis found 1.1e-7 rad with seq xyz at 90 degrees pitch; 2.0e-7 is the worst
    # of 100,000 rotations drawn near lock)
    assert llm_to_pose(llm, home).isclose(pose, atol_m=1e-12, atol_rad=5e-7)


@FAST
@given(values=st.tuples(points, st.tuples(*[st.floats(-179, 179)] * 3)), home=homes)
def test_llm_values_round_trip_through_poses(values, home):
    position_mm, angles = values[0] * 1000.0, np.array(values[1])
    angles[1] = np.clip(angles[1], -89.0, 89.0)  # away from gimbal lock: angles are unique
    llm = LLMPose(position_mm, angles)
    back = pose_to_llm(llm_to_pose(llm, home), home)
    np.testing.assert_allclose(back.position_mm, position_mm, atol=1e-9)
    np.testing.assert_allclose(back.euler_deg, angles, atol=1e-7)


@FAST
@given(array=pose_arrays(), home=homes)
def test_array_conversions_round_trip_and_match_the_single_pose_ones(array, home):
    values = pose_array_to_llm(array, home)
    assert values.shape == (len(array), 6)
    first = pose_to_llm(Pose.from_pos_quat(array[0]), home)
    np.testing.assert_allclose(values[0], first.as_array(), atol=1e-9)
    back = llm_array_to_pose_array(values, home)
    np.testing.assert_allclose(back[:, :3], array[:, :3], atol=1e-12)
    rot_error = angle_between(Rotation.from_quat(back[:, 3:]), Rotation.from_quat(array[:, 3:]))
    assert np.all(rot_error < 1e-9)


def test_rotation_is_relative_to_home():
    home = Rotation.from_euler("xyz", [180, 0, 0], degrees=True)  # gripper pointing down
    turned = home * Rotation.from_euler("xyz", [0, 0, 90], degrees=True)
    llm = pose_to_llm(Pose(np.zeros(3), turned), home)
    np.testing.assert_allclose(llm.euler_deg, [0.0, 0.0, 90.0], atol=1e-12)
    np.testing.assert_allclose(
        pose_to_llm(Pose(np.zeros(3), home), home).euler_deg, 0.0, atol=1e-12
    )


def test_convention_is_extrinsic_xyz_roll_pitch_yaw():
    assert EULER_SEQ == "xyz"
    rotation = (
        Rotation.from_euler("z", 30, degrees=True)
        * Rotation.from_euler("y", 20, degrees=True)
        * Rotation.from_euler("x", 10, degrees=True)
    )  # R_z(yaw) R_y(pitch) R_x(roll)
    np.testing.assert_allclose(pose_to_llm(Pose(np.zeros(3), rotation)).euler_deg, [10, 20, 30])


def test_format_llm_pose():
    pose = Pose(np.array([0.412, -0.0315, 0.02]), Rotation.from_euler("z", 90, degrees=True))
    text = format_llm_pose(pose_to_llm(pose))
    assert text == "x=412.0 y=-31.5 z=20.0 mm, roll=0.0 pitch=0.0 yaw=90.0 deg"
    assert format_llm_pose(LLMPose([-0.01, 1.26, 0], [-0.04, 0, 5]), decimals=1) == (
        "x=0.0 y=1.3 z=0.0 mm, roll=0.0 pitch=0.0 yaw=5.0 deg"
    )
    assert format_llm_pose(LLMPose([1, 2, 3], [4, 5, 6], seq="ZYX"), decimals=0) == (
        "x=1 y=2 z=3 mm, euler_ZYX=(4, 5, 6) deg"
    )


def test_gimbal_lock_is_silent_and_still_round_trips():
    pose = Pose(np.ones(3), Rotation.from_euler("xyz", [30, 90, 10], degrees=True))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        llm = pose_to_llm(pose)
    assert llm_to_pose(llm).isclose(pose, atol_m=1e-12, atol_rad=1e-9)


def test_llm_pose_is_read_only_and_validated():
    llm = LLMPose([1, 2, 3], [0, 0, 0])
    with pytest.raises(ValueError, match="read-only"):
        llm.position_mm[0] = 5.0
    with pytest.raises(ValueError, match=r"position_mm must have 3 elements, got shape \(2,\)"):
        LLMPose([1, 2], [0, 0, 0])
    with pytest.raises(ValueError, match=r"euler_deg must be finite, got \[0.0, nan, 0.0\]"):
        LLMPose([1, 2, 3], [0, np.nan, 0])
    with pytest.raises(ValueError, match=r"seq must be a 3-letter scipy Euler sequence.*'xy'"):
        LLMPose([1, 2, 3], [0, 0, 0], seq="xy")
    with pytest.raises(ValueError, match=r"values must have shape \(6,\).*got shape \(5,\)"):
        LLMPose.from_array(np.zeros(5))
    np.testing.assert_array_equal(LLMPose.from_array(np.arange(6.0)).as_array(), np.arange(6.0))


def test_invalid_arrays_raise():
    with pytest.raises(ValueError, match=r"values must have shape \(T, 6\).*got \(3, 7\)"):
        llm_array_to_pose_array(np.zeros((3, 7)))
    with pytest.raises(ValueError, match="values must be finite"):
        llm_array_to_pose_array(np.full((1, 6), np.inf))
    with pytest.raises(ValueError, match=r"seq must be a 3-letter scipy Euler sequence.*'xYz'"):
        pose_array_to_llm(np.array([[0, 0, 0, 0, 0, 0, 1.0]]), seq="xYz")
    with pytest.raises(ValueError, match=r"decimals must be a non-negative int, got -1"):
        format_llm_pose(LLMPose([1, 2, 3], [0, 0, 0]), decimals=-1)
