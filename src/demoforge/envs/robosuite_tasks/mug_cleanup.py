"""Mug cleanup: open the drawer, put the mug in it, close the drawer.

The cabinet (a fixture) is a box shell open at the front; its drawer slides out on a slide
joint and carries a block handle on its front panel. The mug is a cylinder with a box
handle sticking out of its side. Cabinet frame: origin on the table at the middle of the
cabinet's open front, x pointing into the cabinet (the drawer opens along -x), z up.
Drawer frame: origin level with the table under the drawer's centre, axes as the
cabinet's. Mug frame: origin at the cylinder's centre, its handle on the -x side.
"""

from __future__ import annotations

import numpy as np

from demoforge.core import Pose, Scene
from demoforge.envs.registry import task_spec
from demoforge.envs.robosuite_tasks import mjcf
from demoforge.envs.robosuite_tasks.world import TABLE_TOP, SuiteTask, relative_pose, yaw_pose

INNER = (0.07, 0.08)  # [m] half-extents (x, y) of the drawer's inside
WALL = 0.005  # [m] wall thickness (drawer and cabinet)
DRAWER_BOTTOM = 0.012  # [m] underside of the drawer above the table
FLOOR = 0.02  # [m] top of the drawer's floor above the table
DRAWER_WALL_TOP = 0.07  # [m] drawer side and back walls end here above the table
PANEL_TOP = 0.096  # [m] top of the drawer's front panel above the table
CABINET_TOP = 0.11  # [m] top of the cabinet above the table
TRAVEL = 0.19  # [m] how far the drawer slides out
DRAWER_CLOSED = 0.01  # [m] a drawer out less than this is closed
HANDLE_REACH = 0.05  # [m] the drawer handle sticks this far out of the front panel
HANDLE_HALF = (HANDLE_REACH / 2, 0.008, 0.012)  # [m]
HANDLE_Z = 0.07  # [m] drawer handle centre above the table
HANDLE_GRIP = 0.014  # [m] grip point back from the handle's tip
MUG_RADIUS = 0.03  # [m]
MUG_HALF_HEIGHT = 0.035  # [m]
MUG_HANDLE_HALF = (0.016, 0.006, 0.018)  # [m] box handle, thin along the mug's y
MUG_HANDLE_Z = 0.008  # [m] mug handle centre above the mug's centre
MUG_GRIP = MUG_RADIUS + 2 * MUG_HANDLE_HALF[0] - 0.01  # [m] grip point from the mug axis
MUG_UPRIGHT = np.radians(15.0)  # [rad] most tilt of a mug that counts as upright

DEPTH = INNER[0] + WALL + 0.003  # [m] half-depth of the cabinet's cavity

CABINET_COLOUR = (0.55, 0.4, 0.25, 1.0)
DRAWER_COLOUR = (0.75, 0.6, 0.4, 1.0)
HANDLE_COLOUR = (0.2, 0.2, 0.22, 1.0)
MUG_COLOUR = (0.2, 0.45, 0.8, 1.0)

D0_CABINET = (0.08, -0.17, 0.0)  # x, y [m], yaw [rad]
D0_MUG = ((-0.1, -0.04), (0.1, 0.16), (-np.pi / 18, np.pi / 18))  # x, y [m], yaw [rad]
D1_CABINET = ((0.04, 0.12), (-0.22, -0.13), (-np.pi / 6, np.pi / 6))
D1_MUG = ((-0.12, 0.0), (0.08, 0.2), (-5 * np.pi / 18, 5 * np.pi / 18))  # yaw ±50°
MIN_MUG_CLEARANCE = 0.18  # [m] mug to the open drawer's centre, in xy
_OUT = -INNER[0] - WALL  # [m] x of the front panel's outer face, drawer frame
_HANDLE_GRIP = Pose.from_position([_OUT - HANDLE_REACH + HANDLE_GRIP, 0.0, HANDLE_Z])
_DRAWER_FLOOR = Pose.from_position([0.0, 0.0, FLOOR])
_DRAWER_IN_CABINET = Pose.from_position([DEPTH, 0.0, 0.0])  # the closed drawer


def _cabinet() -> str:
    cx, cy = DEPTH, INNER[1] + 2 * WALL + 0.003  # cavity half-extents
    height = CABINET_TOP / 2
    shell = [
        mjcf.box("cabinet_bottom", (0, 0, 0.005), (cx, cy, 0.005), CABINET_COLOUR),
        mjcf.box("cabinet_top", (0, 0, CABINET_TOP - 0.005), (cx, cy, 0.005), CABINET_COLOUR),
        mjcf.box(
            "cabinet_back", (cx + WALL / 2, 0, height), (WALL / 2, cy, height), CABINET_COLOUR
        ),
        mjcf.box(
            "cabinet_left", (0, cy + WALL / 2, height), (cx, WALL / 2, height), CABINET_COLOUR
        ),
        mjcf.box(
            "cabinet_right", (0, -cy - WALL / 2, height), (cx, WALL / 2, height), CABINET_COLOUR
        ),
    ]
    return mjcf.body(
        "cabinet", (0, 0, TABLE_TOP), [mjcf.body("cabinet_shell", (cx, 0, 0), shell), _drawer()]
    )


def _drawer() -> str:
    ix, iy = INNER
    wall_half = (DRAWER_WALL_TOP - DRAWER_BOTTOM) / 2
    wall_z = DRAWER_BOTTOM + wall_half
    panel_half = (PANEL_TOP - DRAWER_BOTTOM) / 2
    floor_half = (FLOOR - DRAWER_BOTTOM) / 2
    geoms = [
        mjcf.box(
            "drawer_floor", (0, 0, DRAWER_BOTTOM + floor_half), (ix, iy, floor_half), DRAWER_COLOUR
        ),
        mjcf.box(
            "drawer_back",
            (ix + WALL / 2, 0, wall_z),
            (WALL / 2, iy + WALL, wall_half),
            DRAWER_COLOUR,
        ),
        mjcf.box(
            "drawer_left", (0, iy + WALL / 2, wall_z), (ix, WALL / 2, wall_half), DRAWER_COLOUR
        ),
        mjcf.box(
            "drawer_right", (0, -iy - WALL / 2, wall_z), (ix, WALL / 2, wall_half), DRAWER_COLOUR
        ),
        mjcf.box(
            "drawer_panel",
            (-ix - WALL / 2, 0, DRAWER_BOTTOM + panel_half),
            (WALL / 2, iy + WALL, panel_half),
            DRAWER_COLOUR,
        ),
        mjcf.box("drawer_handle", (_OUT - HANDLE_HALF[0], 0, HANDLE_Z), HANDLE_HALF, HANDLE_COLOUR),
    ]
    joint = mjcf.slide("drawer_slide", (-1, 0, 0), 0.0, TRAVEL, damping=5.0, frictionloss=2.0)
    return mjcf.body("drawer", (DEPTH, 0, 0), geoms, joint=joint)


def _mug() -> str:
    attrs = mjcf.object_attrs(250.0)
    hx = MUG_HANDLE_HALF[0]
    geoms = [
        mjcf.cylinder("mug_body", (0, 0, 0), MUG_RADIUS, MUG_HALF_HEIGHT, MUG_COLOUR, extra=attrs),
        mjcf.box(
            "mug_handle",
            (-MUG_RADIUS - hx + 0.002, 0, MUG_HANDLE_Z),
            MUG_HANDLE_HALF,
            MUG_COLOUR,
            extra=attrs,
        ),
    ]
    return mjcf.free_body("mug", geoms)


def mug_grip_point() -> Pose:
    """Where the gripper holds the mug's handle, in the mug's frame (mug yaw = grip yaw)."""
    return Pose.from_position([-MUG_GRIP, 0.0, MUG_HANDLE_Z])


def drawer_handle_grip() -> Pose:
    """Where the gripper holds the closed drawer's handle, in the cabinet's frame."""
    return _DRAWER_IN_CABINET @ _HANDLE_GRIP


def open_drawer_floor(cabinet: Pose) -> Pose:
    """The centre of the fully open drawer's floor, world frame."""
    return cabinet @ _DRAWER_IN_CABINET @ Pose.from_position([-TRAVEL, 0.0, FLOOR])


class MugCleanup(SuiteTask):
    """The mug into the cabinet's drawer, the drawer closed; ``d0`` scenes."""

    spec = task_spec("mug-cleanup")
    # the plan validator boxes these; the cabinet, with its drawer, is no box
    solid_objects = ("mug",)

    def bodies(self) -> list[str]:
        """The cabinet with its drawer, the mug and the overview camera."""
        return [_cabinet(), _mug(), mjcf.OVERVIEW_CAMERA]

    def sample_scene(self, rng: np.random.Generator, seed: int | None) -> Scene:
        """d0: the cabinet fixed, the mug in a 6 cm square, ±10°; d1: all move, mug ±50°."""
        if self.distribution == "d0":
            cabinet = yaw_pose(D0_CABINET[0], D0_CABINET[1], TABLE_TOP, D0_CABINET[2])
            mug_ranges = D0_MUG
        else:
            (x0, x1), (y0, y1), (a0, a1) = D1_CABINET
            cabinet = yaw_pose(
                rng.uniform(x0, x1), rng.uniform(y0, y1), TABLE_TOP, rng.uniform(a0, a1)
            )
            mug_ranges = D1_MUG
        drawer = open_drawer_floor(cabinet).position
        for _ in range(1000):
            x, y, yaw = (rng.uniform(*r) for r in mug_ranges)
            if np.hypot(x - drawer[0], y - drawer[1]) >= MIN_MUG_CLEARANCE:
                break
        return self.make_scene(cabinet, yaw_pose(x, y, TABLE_TOP, yaw), seed)

    def make_scene(self, cabinet: Pose, mug: Pose, seed: int | None = None) -> Scene:
        """The scene with the cabinet and the mug at these poses (``mug`` at its base [m]).

        The drawer starts closed; its pose and its handle's follow from the cabinet.
        """
        return Scene(
            self.spec.name,
            {
                "cabinet": cabinet,
                "drawer": cabinet @ _DRAWER_IN_CABINET @ _DRAWER_FLOOR,
                "drawer_handle": cabinet @ _DRAWER_IN_CABINET @ _HANDLE_GRIP,
                "mug": mug @ Pose.from_position([0.0, 0.0, MUG_HALF_HEIGHT]),
            },
            params={"distribution": self.distribution},
            seed=seed,
        )

    def apply_scene(self, scene: Scene) -> None:
        """Place the cabinet (drawer closed) and the mug."""
        self.set_fixture_pose("cabinet", scene.object_poses["cabinet"])
        self.set_free_pose("mug", scene.object_poses["mug"])
        self.set_joint_position("drawer_slide", 0.0)

    def object_poses(self) -> dict[str, Pose]:
        """Cabinet, drawer (its floor's centre), drawer handle (its grip point), mug."""
        drawer = self.body_pose("drawer")
        return {
            "cabinet": self.body_pose("cabinet"),
            "drawer": drawer @ _DRAWER_FLOOR,
            "drawer_handle": drawer @ _HANDLE_GRIP,
            "mug": self.body_pose("mug"),
        }

    def success_report(self) -> dict[str, bool]:
        """The mug stands upright inside the drawer, on its floor; the drawer is closed."""
        mug = relative_pose(self.body_pose("drawer") @ _DRAWER_FLOOR, self.body_pose("mug"))
        inside = bool(np.all(np.abs(mug.position[:2]) < np.array(INNER) - MUG_RADIUS + 0.005))
        down = bool(mug.position[2] < MUG_HALF_HEIGHT + 0.01)
        tilt = float(np.arccos(np.clip(mug.rotation.as_matrix()[2, 2], -1.0, 1.0)))
        return {
            "mug_in_drawer": inside and down,
            "mug_upright": tilt < MUG_UPRIGHT,
            "drawer_closed": self.joint_position("drawer_slide") < DRAWER_CLOSED,
        }


class MugCleanupD1(MugCleanup):
    """Mug cleanup with ``d1`` scenes: the cabinet moves and turns by up to 30°, the mug by 50°."""

    spec = task_spec("mug-cleanup-d1")
    distribution = "d1"
