"""Sphere and box overlap depths: exact on axis-aligned cases, invariant under rigid motion."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.geometry.boxes import Box, box_depth, box_overlap, sphere_depth, way_out

from .strategies import FAST, points, rotations

half = st.tuples(*[st.floats(0.005, 0.3)] * 3).map(np.array)


def cube(name: str, x: float, y: float, z: float, size: float = 0.04) -> Box:
    return Box(name, Pose.from_position([x, y, z]), np.full(3, size / 2))


def test_sphere_depth_outside_inside_and_touching() -> None:
    box = cube("b", 0.0, 0.0, 0.0)
    assert sphere_depth([0.05, 0.0, 0.0], 0.01, box) == pytest.approx(-0.02)  # 2 cm apart
    assert sphere_depth([0.03, 0.0, 0.0], 0.01, box) == pytest.approx(0.0)  # touching
    assert sphere_depth([0.0, 0.0, 0.015], 0.01, box) == pytest.approx(0.015)  # 5 mm to the top
    corner = sphere_depth([0.03, 0.03, 0.03], 0.0, box)
    assert corner == pytest.approx(-np.sqrt(3) * 0.01)


def test_box_depth_stacked_side_by_side_and_crossed() -> None:
    base = cube("base", 0.0, 0.0, 0.02)
    assert box_depth(base, cube("on top", 0.0, 0.0, 0.06)) == pytest.approx(0.0, abs=1e-12)
    assert box_depth(base, cube("sunk", 0.01, 0.0, 0.05)) == pytest.approx(0.01)
    assert box_depth(base, cube("beside", 0.07, 0.0, 0.02)) == pytest.approx(-0.03)
    turned = Box("turned", Pose(np.array([0.0, 0.0, 0.02]), Rotation.from_euler("z", 45,
                 degrees=True)), np.full(3, 0.02))  # fmt: skip
    assert box_depth(base, turned) > 0.02


def test_the_axis_of_least_overlap_names_the_face_one_box_entered_by() -> None:
    base = cube("base", 0.0, 0.0, 0.02)
    depth, axis = box_overlap(cube("set down", 0.005, 0.0, 0.05), base)  # from above
    assert depth == pytest.approx(0.01) and axis == pytest.approx([0.0, 0.0, -1.0])
    depth, axis = box_overlap(cube("dragged", -0.03, 0.0, 0.02), base)  # from the side
    assert depth == pytest.approx(0.01) and axis == pytest.approx([1.0, 0.0, 0.0])
    assert way_out([0.0, 0.0, 0.05], base) == pytest.approx([0.0, 0.0, 1.0])
    assert way_out([0.0, -0.035, 0.02], base) == pytest.approx([0.0, -1.0, 0.0])
    assert way_out([0.015, 0.0, 0.025], base) == pytest.approx([1.0, 0.0, 0.0])  # inside


@FAST
@given(half, half, points, rotations, points, rotations, rotations)
def test_depths_do_not_depend_on_the_frame(
    ha: np.ndarray, hb: np.ndarray, pa: np.ndarray, ra: Rotation, pb: np.ndarray,
    rb: Rotation, frame: Rotation,
) -> None:  # fmt: skip
    a, b = Box("a", Pose(pa * 0.2, ra), ha), Box("b", Pose(pb * 0.2, rb), hb)
    moved = Pose(np.array([0.3, -0.1, 0.5]), frame)
    a2, b2 = a.moved(moved @ a.pose), b.moved(moved @ b.pose)
    assert box_depth(a, b) == pytest.approx(box_depth(a2, b2), abs=1e-9)
    assert box_depth(a, b) == pytest.approx(box_depth(b, a), abs=1e-9)
    assert np.linalg.norm(box_overlap(a, b)[1]) == pytest.approx(1.0)
    centre = pb * 0.2
    moved_centre = moved.position + moved.rotation.apply(centre)
    assert sphere_depth(centre, 0.01, a) == pytest.approx(
        sphere_depth(moved_centre, 0.01, a2), abs=1e-9
    )


@FAST
@given(half, points, rotations)
def test_a_box_overlaps_itself_by_its_smallest_extent(h: np.ndarray, p: np.ndarray,
                                                      r: Rotation) -> None:  # fmt: skip
    box = Box("a", Pose(p, r), h)
    assert box_depth(box, box) == pytest.approx(2 * h.min(), abs=1e-9)
    assert sphere_depth(p, 0.0, box) == pytest.approx(h.min(), abs=1e-9)


def test_bad_extents_are_refused() -> None:
    with pytest.raises(ValueError, match="half_extents"):
        Box("b", Pose.identity(), np.array([0.1, -0.1, 0.1]))
