"""Coffee, to MimicGen's definition: the pod into the machine's pod holder, then the lid shut.

Sizes, joint range, placement ranges and the success check are MimicGen's
(``mimicgen/envs/robosuite/coffee.py`` and the coffee machine's parts under
``mimicgen/models/robosuite/``); benchmarks/results/robosuite-fidelity.md lists each with its
source. The bodies are ours, from primitives: a part MimicGen draws as a mesh is a box (a
cylinder for the pod) of the mesh's bounding size, and the pod holder is a cup of 64 boxes
with a floor, as MimicGen's CupObject builds it.

Machine frame: origin on the table under MimicGen's machine origin, z up; the tower stands at
−y, the pod holder and the lid stick out over +y. The lid's hinge runs along x at the tower's
front; the lid starts open at its limit of 2π/3, leaning back over the tower.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from demoforge.core import Pose, Scene
from demoforge.envs.registry import task_spec
from demoforge.envs.robosuite_tasks import mjcf
from demoforge.envs.robosuite_tasks.world import TABLE_TOP, SuiteTask, yaw_pose

# MimicGen's parts by their bounding half-sizes [m] (the sites of objects/coffee_*.xml)
BODY_HALF = (0.0865, 0.1005, 0.1105)  # the tower
LID_HALF = (0.0295, 0.044, 0.0095)
BASE_HALF = (0.042, 0.05, 0.005)  # the drip plate in front of the tower
BRIDGE_HALF = (0.01, 0.9 * (LID_HALF[1] - LID_HALF[0]), 0.005)  # tower to pod holder
HOLDER_RADII = (0.025, LID_HALF[0])  # [m] pod holder: inner, outer
HOLDER_HALF_HEIGHT = 0.028  # [m]
HOLDER_FLOOR = (0.005, 0.002)  # [m] floor half-thickness, its lift off the cup's bottom
MUG_RADII = (0.025, 0.03)  # [m] the cup fixed on the drip plate
MUG_HALF_HEIGHT = 0.025  # [m]
MUG_FLOOR = (0.005, 0.005)  # [m]
MUG_HANDLE_RADII = (0.01, 0.015)  # [m] a half ring
MUG_HANDLE_HALF_THICKNESS = 0.003  # [m]
RING_BOXES = 64  # boxes per ring (each cup; the handle keeps 33)
POD_RADIUS = 0.0243  # [m]
POD_HALF_HEIGHT = 0.023103  # [m]
LID_OPEN = 2 * np.pi / 3  # [rad] the hinge's upper limit, where the lid starts
LID_DAMPING = 0.005  # [N·m·s/rad]
LID_CLOSED = float(np.radians(15.0))  # [rad] a lid below this angle is closed

# Where MimicGen's layout puts the parts, machine frame [m]: the tower's front face, the
# hinge 1 cm in front of it at mid-lid height, the lid's underside 5 mm above the holder's rim.
TOWER_FRONT = BODY_HALF[1] - BASE_HALF[1]
HINGE = (TOWER_FRONT + 0.01, 2 * BODY_HALF[2] - LID_HALF[2] + 0.005)  # (y, z)
RIM = 2 * BODY_HALF[2] - 2 * LID_HALF[2]  # height of the holder's rim and the bridge's top
HOLDER_CENTRE = (TOWER_FRONT + 2 * BRIDGE_HALF[1] + HOLDER_RADII[1], RIM - HOLDER_HALF_HEIGHT)
# The tower's mesh leaves room under the open lid; our box's top is cut to the closed lid's
# underside, which clears the lid at 2π/3.
TOWER_TOP = HINGE[1] - LID_HALF[2]

BODY_COLOUR = (0.13, 0.13, 0.13, 1.0)
SILVER = (0.839, 0.839, 0.839, 1.0)
HOLDER_COLOUR = (1.0, 0.0, 0.0, 1.0)
# contact of MimicGen's mesh parts (tower, lid, drip plate, pod) and of its cups
MESH_CONTACT = 'solimp="0.998 0.998 0.001" solref="0.001 1" condim="4"'
CUP_CONTACT = 'solimp="0.9 0.95 0.001" solref="0.02 1" condim="4"'
CUP_FLOOR_CONTACT = 'solimp="0.998 0.998 0.001" solref="0.02 1"'

# MimicGen's placement ranges (x, y [m] about the table's centre; yaw [rad]). The pod's
# range never comes within reach of the machine's, so MimicGen's overlap test never fires.
D0_MACHINE = (0.0, -0.1, -np.pi / 6)
D0_POD = ((-0.13, -0.07), (0.17, 0.23))
D1_MACHINE = ((0.05, 0.15), (-0.2, -0.1), (-np.pi / 6, np.pi / 3))
D1_POD = ((-0.2, 0.05), (0.17, 0.3))
_LID_CENTRE = Pose.from_position([0.0, LID_HALF[1], 0.0])  # the lid's centre, hinge frame


def _cup(
    name: str,
    centre: tuple[float, float, float],
    radii: tuple[float, float],
    half_height: float,
    floor: tuple[float, float],
    rgba: tuple[float, ...],
) -> list[str]:
    """A cup as MimicGen's CupObject: a ring of boxes and a floor disc a little off its bottom."""
    walls = mjcf.ring(
        f"{name}_wall", centre, radii, half_height, rgba, count=RING_BOXES, extra=CUP_CONTACT
    )
    middle = np.cos(np.pi / RING_BOXES) * (radii[0] + radii[1]) / 2  # the ring's mid radius
    floor_z = centre[2] - half_height + floor[0] + floor[1]
    disc = mjcf.cylinder(
        f"{name}_floor",
        (centre[0], centre[1], floor_z),
        middle,
        floor[0],
        rgba,
        extra=CUP_FLOOR_CONTACT,
    )
    return [*walls, disc]


def _mug() -> list[str]:
    """The cup fixed on the drip plate, under the pod holder, its handle toward machine +x."""
    centre = (0.0, HOLDER_CENTRE[0], 2 * BASE_HALF[2] + MUG_HALF_HEIGHT)
    cup = _cup("mug", centre, MUG_RADII, MUG_HALF_HEIGHT, MUG_FLOOR, SILVER)
    # the handle ring stands upright on the cup's side, in the x-z plane
    turn = Rotation.from_euler("z", -np.pi / 2) * Rotation.from_euler("y", np.pi / 2)
    offset = MUG_RADII[1] + MUG_HANDLE_RADII[1] * np.sin(np.pi / RING_BOXES)
    handle = mjcf.ring(
        "mug_handle",
        (offset, centre[1], centre[2]),
        MUG_HANDLE_RADII,
        MUG_HANDLE_HALF_THICKNESS,
        SILVER,
        count=RING_BOXES,
        half=True,
        rotation=turn,
        extra=CUP_CONTACT,
    )
    return [*cup, *handle]


def _machine() -> str:
    tower_y = TOWER_FRONT - BODY_HALF[1]
    tower = mjcf.box(
        "tower",
        (0, tower_y, TOWER_TOP / 2),
        (BODY_HALF[0], BODY_HALF[1], TOWER_TOP / 2),
        BODY_COLOUR,
        extra=MESH_CONTACT,
    )
    base = mjcf.box(
        "drip_plate",
        (0, TOWER_FRONT + BASE_HALF[1], BASE_HALF[2]),
        BASE_HALF,
        BODY_COLOUR,
        extra=MESH_CONTACT,
    )
    bridge = mjcf.box(
        "bridge", (0, TOWER_FRONT + BRIDGE_HALF[1], RIM - BRIDGE_HALF[2]), BRIDGE_HALF, SILVER
    )
    # the holder is a body of its own, at the cup's centre (MimicGen's pod holder frame)
    cup = _cup("holder", (0, 0, 0), HOLDER_RADII, HOLDER_HALF_HEIGHT, HOLDER_FLOOR, HOLDER_COLOUR)
    holder = mjcf.body("pod_holder", (0, *HOLDER_CENTRE), cup)
    plate = mjcf.box(
        "lid_plate",
        (0.0, LID_HALF[1], 0.0),
        LID_HALF,
        SILVER,
        extra=f'density="1000" friction="0.95 0.3 0.1" {MESH_CONTACT}',
    )
    lid = mjcf.body(
        "lid",
        (0, *HINGE),
        [plate],
        joint=mjcf.hinge("lid_hinge", (1, 0, 0), 0.0, LID_OPEN, damping=LID_DAMPING),
    )
    parts = [tower, base, bridge, *_mug(), holder, lid]
    return mjcf.body("coffee_machine", (0, 0, TABLE_TOP), parts)


def _pod() -> str:
    geom = mjcf.cylinder(
        "pod_geom",
        (0, 0, 0),
        POD_RADIUS,
        POD_HALF_HEIGHT,
        SILVER,
        extra=f'density="100" friction="1 1 1" {MESH_CONTACT}',
    )
    return mjcf.free_body("coffee_pod", [geom])


class Coffee(SuiteTask):
    """Pod into the coffee machine's pod holder, then the lid closed; ``d0`` scenes."""

    spec = task_spec("coffee")
    # the plan validator boxes these; the machine, with its holder, is no box
    solid_objects = ("coffee_pod",)

    def bodies(self) -> list[str]:
        """The machine with its lid, the pod and the overview camera."""
        return [_machine(), _pod(), mjcf.OVERVIEW_CAMERA]

    def sample_scene(self, rng: np.random.Generator, seed: int | None) -> Scene:
        """d0: the machine fixed, the pod in a 6 cm square; d1: MimicGen's wider ranges."""
        if self.distribution == "d0":
            machine = yaw_pose(D0_MACHINE[0], D0_MACHINE[1], TABLE_TOP, D0_MACHINE[2])
            (px, py) = D0_POD
        else:
            (x0, x1), (y0, y1), (a0, a1) = D1_MACHINE
            machine = yaw_pose(
                rng.uniform(x0, x1), rng.uniform(y0, y1), TABLE_TOP, rng.uniform(a0, a1)
            )
            (px, py) = D1_POD
        pod = yaw_pose(rng.uniform(*px), rng.uniform(*py), TABLE_TOP, 0.0)
        return self.make_scene(machine, pod, seed)

    def make_scene(self, machine: Pose, pod: Pose, seed: int | None = None) -> Scene:
        """The scene with the machine and the pod at these poses (``pod`` at its base [m]).

        The holder and the (open) lid follow from the machine.
        """
        hinge = Pose(np.array([0.0, *HINGE]), Rotation.from_euler("x", LID_OPEN))
        return Scene(
            self.spec.name,
            {
                "coffee_machine": machine,
                "pod_holder": machine @ Pose.from_position([0.0, *HOLDER_CENTRE]),
                "lid": machine @ hinge @ _LID_CENTRE,
                "coffee_pod": pod @ Pose.from_position([0.0, 0.0, POD_HALF_HEIGHT]),
            },
            params={"distribution": self.distribution},
            seed=seed,
        )

    def apply_scene(self, scene: Scene) -> None:
        """Place the machine and the pod; open the lid."""
        self.set_fixture_pose("coffee_machine", scene.object_poses["coffee_machine"])
        self.set_free_pose("coffee_pod", scene.object_poses["coffee_pod"])
        self.set_joint_position("lid_hinge", LID_OPEN)

    def object_poses(self) -> dict[str, Pose]:
        """Machine, pod holder (the cup's centre), lid (its centre: it moves as it shuts), pod."""
        poses = {name: self.body_pose(name) for name in ("coffee_machine", "pod_holder")}
        poses["lid"] = self.body_pose("lid") @ _LID_CENTRE
        poses["coffee_pod"] = self.body_pose("coffee_pod")
        return poses

    def success_report(self) -> dict[str, bool]:
        """MimicGen's check: the pod within the holder, between its bottom and the lid; lid shut.

        Within: the pod's axis no further from the holder's than the outer radii differ
        (MimicGen's ``r_diff``); between: the pod's bottom above the holder cup's bottom, its
        top below the lid's underside.
        """
        holder = self.body_pose("pod_holder").position
        pod = self.body_pose("coffee_pod").position
        lid = (self.body_pose("lid") @ _LID_CENTRE).position
        within = np.linalg.norm(pod[:2] - holder[:2]) <= HOLDER_RADII[1] - POD_RADIUS
        above_bottom = pod[2] - POD_HALF_HEIGHT >= holder[2] - HOLDER_HALF_HEIGHT
        below_lid = pod[2] + POD_HALF_HEIGHT <= lid[2] - LID_HALF[2]
        return {
            "pod_in_holder": bool(within and above_bottom and below_lid),
            "lid_closed": self.joint_position("lid_hinge") < LID_CLOSED,
        }


class CoffeeD1(Coffee):
    """Coffee with MimicGen's ``d1`` scenes: the machine moves and turns (−30° to 60°)."""

    spec = task_spec("coffee-d1")
    distribution = "d1"
