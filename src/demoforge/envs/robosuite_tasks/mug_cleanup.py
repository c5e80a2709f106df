"""Mug cleanup, to MimicGen's definition: open the drawer, put the mug in it, close the drawer.

Sizes, joint range, placement ranges and the success check are MimicGen's
(``mimicgen/envs/robosuite/mug_cleanup.py``, its DrawerObject's ``drawer.xml`` and the ShapeNet
mug 3143a4ac at scale 0.8); benchmarks/results/robosuite-fidelity.md lists each with its
source. The cabinet and drawer are MimicGen's own boxes and capsules (the handle's capsules are
cylinders here, of the same radius and their caps' length). The mug, a mesh in MimicGen, is a
cup of the mesh's bounding sizes: a ring of boxes on a floor, open at the top, with a handle of
three boxes, its loop's bounding box.

Cabinet frame: MimicGen's drawer object's origin, 5 mm over the table, z up; the drawer slides
along the cabinet's y and opens toward −y (its joint position is negative when open). Drawer
frame: MimicGen's ``drawer_link``, 1 cm in front of the cabinet's origin, 7.6 cm up. Mug frame:
the mesh's origin, 3.1 cm over the mug's bottom and 1.76 cm off its axis toward the handle,
which sticks out along +y.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from demoforge.core import Pose, Scene
from demoforge.envs.registry import task_spec
from demoforge.envs.robosuite_tasks import mjcf
from demoforge.envs.robosuite_tasks.mjcf import Vec
from demoforge.envs.robosuite_tasks.world import TABLE_TOP, SuiteTask, yaw_pose

# -- the cabinet and its drawer (drawer.xml): (centre, half-size) [m] of each box
CABINET_LIFT = 0.005  # [m] the cabinet's origin over the table (MimicGen's z of 0.805)
CABINET_BOXES = {
    "cabinet_left": ((-0.11, 0.0, 0.065), (0.008, 0.112, 0.064)),
    "cabinet_right": ((0.11, 0.0, 0.065), (0.008, 0.112, 0.064)),
    "cabinet_back": ((0.0, 0.092, 0.062), (0.102, 0.008, 0.064)),
    "cabinet_bottom": ((0.0, -0.008, 0.004), (0.102, 0.102, 0.014)),
    "cabinet_top": ((0.0, 0.01, 0.121), (0.102, 0.102, 0.008)),
    "cabinet_post_left": ((-0.102, -0.1, 0.065), (0.012, 0.012, 0.064)),
    "cabinet_post_right": ((0.102, -0.1, 0.065), (0.012, 0.012, 0.064)),
}
DRAWER_ORIGIN = (0.0, -0.01, 0.076)  # [m] drawer frame in the cabinet frame
DRAWER_BOXES = {
    "drawer_front": ((0.0, -0.095, 0.007), (0.088, 0.010, 0.046)),
    "drawer_back": ((0.0, 0.065, 0.008), (0.095, 0.008, 0.028)),
    "drawer_left": ((-0.072, 0.0, 0.0), (0.008, 0.084, 0.028)),
    "drawer_right": ((0.072, 0.0, 0.0), (0.008, 0.084, 0.028)),
    "drawer_bottom": ((0.0, 0.0, -0.04), (0.08, 0.09, 0.008)),
}
HANDLE_RADIUS = 0.009  # [m] of the handle's bar and its two posts
HANDLE_BAR = ((0.0, -0.16, 0.04), 0.05)  # [m] centre (drawer frame), half-length along x
HANDLE_POSTS = (((-0.05, -0.13, 0.04), 0.03), ((0.05, -0.13, 0.04), 0.03))  # along y
DRAWER_MASS = 7.85398  # [kg] the drawer's own inertial (its geoms' masses are not used)
DRAWER_INERTIA = ((0.0, 0.0, 0.35), (0.923301, 0.764585, 0.168533), (0.5, 0.5, 0.5, 0.5))
DRAWER_RANGE = (-1.0, 0.0)  # [m] of the slide; the front posts stop the drawer at −0.135
DRAWER_DAMPING = 100.0  # [N·s/m]
DRAWER_CLOSED = -0.01  # [m] a drawer further in than this is closed
# how far the drawer comes out: its back wall's front face meets the front posts' back faces
DRAWER_TRAVEL = (
    DRAWER_BOXES["drawer_back"][0][1]
    - DRAWER_BOXES["drawer_back"][1][1]
    + DRAWER_ORIGIN[1]
    - CABINET_BOXES["cabinet_post_left"][0][1]
    - CABINET_BOXES["cabinet_post_left"][1][1]
)

# -- the mug: ShapeNet 3143a4ac, its model.xml's mesh scale 0.15 times the task's 0.8, read off
# the mesh's collision pieces (mug frame, [m])
MUG_SCALE = 0.15 * 0.8
MUG_AXIS_Y = -0.147 * MUG_SCALE  # the body's axis, off the mesh origin
MUG_BOTTOM, MUG_TOP = -0.2576 * MUG_SCALE, 0.2789 * MUG_SCALE
MUG_RADII = (0.2065 * MUG_SCALE, 0.2395 * MUG_SCALE)  # inner, outer
MUG_FLOOR = 0.0787 * MUG_SCALE  # thickness of the mug's floor
MUG_HANDLE_Y = (0.2436 * MUG_SCALE, 0.2939 * MUG_SCALE)  # the handle's outer bar, from/to
MUG_HANDLE_Z = (-0.087 * MUG_SCALE, 0.181 * MUG_SCALE)  # the handle's loop, bottom/top
MUG_HANDLE_HALF_WIDTH = 0.04 * MUG_SCALE  # along the mug's x
MUG_WALL_BOXES = 32
MUG_DENSITY = 100.0  # [kg/m³]
MUG_DAMPING = 0.0005  # of its free joint
MUG_UPRIGHT = 1e-3  # most 1 − cos(tilt) of a mug that counts as upright (2.56°)
# MimicGen's contact, less its 1 mm margin: a mug resting on the margin's edge hovers there and
# its contact with the drawer's bottom (the success check) comes and goes, step by step
MUG_CONTACT = 'solimp="0.998 0.998 0.001" solref="0.001 1" friction="1 1 1"'

CABINET_COLOUR = (0.55, 0.25, 0.2, 1.0)
HANDLE_COLOUR = (0.8, 0.7, 0.55, 1.0)
MUG_COLOUR = (0.85, 0.78, 0.62, 1.0)

# MimicGen's placement ranges: x, y [m] about the table's centre, yaw [rad]
D0_CABINET = (0.0, 0.3, 0.0)
D0_MUG = ((-0.15, 0.15), (-0.25, -0.1), (0.0, 2 * np.pi))
D1_CABINET = ((-0.15, 0.05), (0.25, 0.35), (-np.pi / 6, np.pi / 6))
D1_MUG = ((-0.25, 0.15), (-0.3, -0.15), (0.0, 2 * np.pi))

_DRAWER_IN_CABINET = Pose.from_position(DRAWER_ORIGIN)  # the closed drawer
_HANDLE_GRIP = Pose.from_position(HANDLE_BAR[0])  # the bar's centre, drawer frame
_ALONG_X = Rotation.from_euler("y", np.pi / 2)  # a cylinder's z axis turned onto x
_ALONG_Y = Rotation.from_euler("x", np.pi / 2)


def _boxes(boxes: Mapping[str, tuple[Vec, Vec]]) -> list[str]:
    return [mjcf.box(name, centre, half, CABINET_COLOUR) for name, (centre, half) in boxes.items()]


def _drawer() -> str:
    (bar, bar_half), posts = HANDLE_BAR, HANDLE_POSTS
    handle = [
        mjcf.cylinder(
            "drawer_handle_bar",
            bar,
            HANDLE_RADIUS,
            bar_half + HANDLE_RADIUS,
            HANDLE_COLOUR,
            rotation=_ALONG_X,
        ),
        *(
            mjcf.cylinder(
                f"drawer_handle_post_{i}",
                centre,
                HANDLE_RADIUS,
                half + HANDLE_RADIUS,
                HANDLE_COLOUR,
                rotation=_ALONG_Y,
            )
            for i, (centre, half) in enumerate(posts)
        ),
    ]
    pos, diagonal, quat = DRAWER_INERTIA
    inertial = mjcf.inertial(
        pos, DRAWER_MASS, diagonal, Rotation.from_quat(quat, scalar_first=True)
    )
    joint = mjcf.slide("drawer_slide", (0, 1, 0), *DRAWER_RANGE, damping=DRAWER_DAMPING)
    return mjcf.body(
        "drawer", DRAWER_ORIGIN, [inertial, *_boxes(DRAWER_BOXES), *handle], joint=joint
    )


def _cabinet() -> str:
    return mjcf.body(
        "cabinet", (0, 0, TABLE_TOP + CABINET_LIFT), [*_boxes(CABINET_BOXES), _drawer()]
    )


def _mug() -> str:
    extra = f'density="{MUG_DENSITY:.6g}" {MUG_CONTACT}'
    half_height = (MUG_TOP - MUG_BOTTOM) / 2
    centre = (0.0, MUG_AXIS_Y, MUG_BOTTOM + half_height)
    walls = mjcf.ring(
        "mug_wall", centre, MUG_RADII, half_height, MUG_COLOUR, count=MUG_WALL_BOXES, extra=extra
    )
    middle = np.cos(np.pi / MUG_WALL_BOXES) * sum(MUG_RADII) / 2  # into the wall, all round
    floor = mjcf.cylinder(
        "mug_floor",
        (0.0, MUG_AXIS_Y, MUG_BOTTOM + MUG_FLOOR / 2),
        middle,
        MUG_FLOOR / 2,
        MUG_COLOUR,
        extra=extra,
    )
    return mjcf.free_body("mug", [*walls, floor, *_mug_handle(extra)], damping=MUG_DAMPING)


def _mug_handle(extra: str) -> list[str]:
    """The handle's loop as a C of boxes: top and bottom bars from the wall, an outer bar."""
    (y0, y1), (z0, z1) = MUG_HANDLE_Y, MUG_HANDLE_Z
    thick = (y1 - y0) / 2  # the loop's half-thickness, the outer bar's measured
    wall = MUG_AXIS_Y + MUG_RADII[0]  # the bars start inside the wall, so they join it
    bar_half = (MUG_HANDLE_HALF_WIDTH, (y1 - wall) / 2, thick)
    bar_y = (y1 + wall) / 2
    return [
        mjcf.box(
            "mug_handle_outer",
            (0.0, y0 + thick, (z0 + z1) / 2),
            (MUG_HANDLE_HALF_WIDTH, thick, (z1 - z0) / 2),
            MUG_COLOUR,
            extra=extra,
        ),
        mjcf.box("mug_handle_top", (0.0, bar_y, z1 - thick), bar_half, MUG_COLOUR, extra=extra),
        mjcf.box("mug_handle_bottom", (0.0, bar_y, z0 + thick), bar_half, MUG_COLOUR, extra=extra),
    ]


def drawer_in_cabinet(opening: float) -> Pose:
    """The drawer frame in the cabinet frame, the drawer pulled out by ``opening`` [m]."""
    return _DRAWER_IN_CABINET @ Pose.from_position([0.0, -opening, 0.0])


def handle_grip() -> Pose:
    """The middle of the drawer handle's bar, in the drawer frame."""
    return _HANDLE_GRIP


def drawer_cavity() -> Pose:
    """The middle of the drawer's inside on its bottom's top face, in the drawer frame."""
    front = DRAWER_BOXES["drawer_front"][0][1] + DRAWER_BOXES["drawer_front"][1][1]
    back = DRAWER_BOXES["drawer_back"][0][1] - DRAWER_BOXES["drawer_back"][1][1]
    centre, half = DRAWER_BOXES["drawer_bottom"]
    return Pose.from_position([centre[0], (front + back) / 2, centre[2] + half[2]])


def mug_extent_centre() -> Pose:
    """The middle of the mug's extent from its wall's far side to its handle, on its bottom."""
    return Pose.from_position([0.0, (MUG_AXIS_Y - MUG_RADII[1] + MUG_HANDLE_Y[1]) / 2, MUG_BOTTOM])


class MugCleanup(SuiteTask):
    """The mug into the cabinet's drawer, the drawer closed; ``d0`` scenes."""

    spec = task_spec("mug-cleanup")
    # the plan validator boxes these; the cabinet, with its drawer, is no box
    solid_objects = ("mug",)

    def bodies(self) -> list[str]:
        """The cabinet with its drawer, the mug and the overview camera."""
        return [_cabinet(), _mug(), mjcf.OVERVIEW_CAMERA]

    def sample_scene(self, rng: np.random.Generator, seed: int | None) -> Scene:
        """d0: the cabinet fixed; d1: it moves and turns (±30°); the mug at any yaw in both.

        MimicGen's placement sampler keeps objects apart; its ranges never bring them near.
        """
        if self.distribution == "d0":
            cabinet = yaw_pose(*D0_CABINET[:2], TABLE_TOP + CABINET_LIFT, D0_CABINET[2])
            mug_ranges = D0_MUG
        else:
            (x0, x1), (y0, y1), (a0, a1) = D1_CABINET
            cabinet = yaw_pose(
                rng.uniform(x0, x1),
                rng.uniform(y0, y1),
                TABLE_TOP + CABINET_LIFT,
                rng.uniform(a0, a1),
            )
            mug_ranges = D1_MUG
        x, y, yaw = (rng.uniform(*r) for r in mug_ranges)
        return self.make_scene(cabinet, yaw_pose(x, y, TABLE_TOP, yaw), seed)

    def make_scene(self, cabinet: Pose, mug: Pose, seed: int | None = None) -> Scene:
        """The scene with the cabinet and the mug at these poses (``mug`` at its bottom [m]).

        The drawer starts closed; its pose and its handle's follow from the cabinet.
        """
        drawer = cabinet @ _DRAWER_IN_CABINET
        return Scene(
            self.spec.name,
            {
                "cabinet": cabinet,
                "drawer": drawer,
                "drawer_handle": drawer @ _HANDLE_GRIP,
                "mug": mug @ Pose.from_position([0.0, 0.0, -MUG_BOTTOM]),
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
        """Cabinet, drawer (MimicGen's drawer link), drawer handle (its bar's middle), mug."""
        drawer = self.body_pose("drawer")
        return {
            "cabinet": self.body_pose("cabinet"),
            "drawer": drawer,
            "drawer_handle": drawer @ _HANDLE_GRIP,
            "mug": self.body_pose("mug"),
        }

    def success_report(self) -> dict[str, bool]:
        """MimicGen's check: the mug touches the drawer's bottom, upright; the drawer closed."""
        z_axis = self.body_pose("mug").rotation.as_matrix()[:, 2]
        return {
            "mug_in_drawer": self.touching("drawer_bottom", "mug"),
            "mug_upright": bool(1.0 - z_axis[2] < MUG_UPRIGHT),
            "drawer_closed": self.joint_position("drawer_slide") > DRAWER_CLOSED,
        }

    def touching(self, geom: str, body: str) -> bool:
        """Whether geom ``geom`` touches any geom of ``body`` now."""
        model, data = self.sim.model, self.sim.data
        target, other = model.geom_name2id(geom), model.body_name2id(body)
        for contact in data.contact[: data.ncon]:
            pair = (contact.geom1, contact.geom2)
            if (
                target in pair
                and model.geom_bodyid[pair[1] if pair[0] == target else pair[0]] == other
            ):
                return True
        return False


class MugCleanupD1(MugCleanup):
    """Mug cleanup with MimicGen's ``d1`` scenes: the cabinet moves and turns by up to 30°."""

    spec = task_spec("mug-cleanup-d1")
    distribution = "d1"
