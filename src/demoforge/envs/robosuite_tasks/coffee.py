"""Coffee: pick up the pod, place it into the machine's holder, close the lid.

The machine (a fixture) is a base box carrying an open-top square holder; a lid hinged at
the holder's back edge starts open, leaning back past vertical against its joint limit.
Machine frame: origin on the table under the holder's centre, x pointing away from the
robot (the lid's hinge is on the +x side), z up.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from demoforge.core import Pose, Scene
from demoforge.envs.registry import task_spec
from demoforge.envs.robosuite_tasks import mjcf
from demoforge.envs.robosuite_tasks.world import TABLE_TOP, SuiteTask, relative_pose, yaw_pose

BASE_HALF = (0.05, 0.05, 0.03)  # [m] machine base box; its top is the holder's floor
FLOOR = 2 * BASE_HALF[2]  # [m] holder floor above the table
HOLDER_INNER = 0.026  # [m] half-width of the holder's opening
WALL = 0.006  # [m] holder wall thickness
WALL_HEIGHT = 0.035  # [m] holder walls above the floor
HINGE = (HOLDER_INNER + WALL, FLOOR + WALL_HEIGHT + 0.025)  # [m] (x, z) of the lid hinge
LID_HALF = (0.036, 0.036, 0.004)  # [m] lid plate; closed, it covers the holder
LID_OPEN = 2.0  # [rad] the lid's start angle, past vertical, on its joint limit
POD_RADIUS = 0.02  # [m]
POD_HALF_HEIGHT = 0.02  # [m]
POD_IN_TOLERANCE = 0.012  # [m] pod axis from the holder's centre, in the holder plane
LID_CLOSED = 0.1  # [rad] a lid below this angle is closed

MACHINE_COLOUR = (0.25, 0.25, 0.28, 1.0)
LID_COLOUR = (0.6, 0.6, 0.65, 1.0)
POD_COLOUR = (0.8, 0.35, 0.1, 1.0)

D0_MACHINE = (0.08, -0.12, 0.0)  # x, y [m], yaw [rad]
D0_POD = ((-0.11, 0.09), (-0.05, 0.15))  # (x range, y range) [m]
D1_MACHINE = ((0.02, 0.12), (-0.2, -0.06), (-np.pi / 6, np.pi / 6))
D1_POD = ((-0.12, 0.02), (0.04, 0.2))
MIN_POD_CLEARANCE = 0.15  # [m] pod to holder centre, in xy
_LID_OPEN_ROTATION = Rotation.from_euler("y", LID_OPEN)
_LID_CENTRE = Pose.from_position([-LID_HALF[0], 0.0, 0.0])  # plate centre in the hinge frame


def _machine() -> str:
    hx, hz = HINGE
    zc = FLOOR + WALL_HEIGHT / 2
    side = HOLDER_INNER + WALL / 2
    walls = [
        mjcf.box(
            "holder_front",
            (-side, 0, zc),
            (WALL / 2, HOLDER_INNER + WALL, WALL_HEIGHT / 2),
            MACHINE_COLOUR,
        ),
        mjcf.box(
            "holder_back",
            (side, 0, zc),
            (WALL / 2, HOLDER_INNER + WALL, WALL_HEIGHT / 2),
            MACHINE_COLOUR,
        ),
        mjcf.box(
            "holder_left", (0, side, zc), (HOLDER_INNER, WALL / 2, WALL_HEIGHT / 2), MACHINE_COLOUR
        ),
        mjcf.box(
            "holder_right",
            (0, -side, zc),
            (HOLDER_INNER, WALL / 2, WALL_HEIGHT / 2),
            MACHINE_COLOUR,
        ),
    ]
    post = mjcf.box(
        "hinge_post",
        (hx + 0.004, 0, (FLOOR + hz) / 2),
        (0.004, 0.012, (hz - FLOOR) / 2),
        MACHINE_COLOUR,
        collide=False,
    )
    lid = mjcf.body(
        "lid",
        (hx, 0, hz),
        [mjcf.box("lid_plate", (-LID_HALF[0], 0, 0), LID_HALF, LID_COLOUR, extra='density="300"')],
        joint=mjcf.hinge("lid_hinge", (0, 1, 0), 0.0, LID_OPEN, damping=0.002),
    )
    holder = mjcf.body("pod_holder", (0, 0, FLOOR), [])
    base = mjcf.box("machine_base", (0, 0, BASE_HALF[2]), BASE_HALF, MACHINE_COLOUR)
    return mjcf.body("coffee_machine", (0, 0, TABLE_TOP), [base, *walls, post, holder, lid])


def _pod() -> str:
    geom = mjcf.cylinder(
        "pod_geom",
        (0, 0, 0),
        POD_RADIUS,
        POD_HALF_HEIGHT,
        POD_COLOUR,
        extra=mjcf.object_attrs(600.0),
    )
    return mjcf.free_body("coffee_pod", [geom])


def _xy_clear(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.linalg.norm(a[:2] - b[:2]) >= MIN_POD_CLEARANCE)


class Coffee(SuiteTask):
    """Pod into the coffee machine's holder, then the lid closed; ``d0`` scenes."""

    spec = task_spec("coffee")
    # the plan validator boxes these; the machine, with its holder, is no box
    solid_objects = ("coffee_pod",)

    def bodies(self) -> list[str]:
        """The machine with its lid, the pod and the overview camera."""
        return [_machine(), _pod(), mjcf.OVERVIEW_CAMERA]

    def sample_scene(self, rng: np.random.Generator, seed: int | None) -> Scene:
        """d0: the machine fixed, the pod in a 6 cm square; d1: both move, yaw included."""
        if self.distribution == "d0":
            machine = yaw_pose(D0_MACHINE[0], D0_MACHINE[1], TABLE_TOP, D0_MACHINE[2])
            pod_ranges = D0_POD
        else:
            (x0, x1), (y0, y1), (a0, a1) = D1_MACHINE
            machine = yaw_pose(
                rng.uniform(x0, x1), rng.uniform(y0, y1), TABLE_TOP, rng.uniform(a0, a1)
            )
            pod_ranges = D1_POD
        for _ in range(1000):
            xy = np.array([rng.uniform(*pod_ranges[0]), rng.uniform(*pod_ranges[1])])
            if _xy_clear(xy, machine.position):
                break
        yaw = rng.uniform(-np.pi, np.pi) if self.distribution == "d1" else 0.0
        return self.make_scene(machine, yaw_pose(xy[0], xy[1], TABLE_TOP, yaw), seed)

    def make_scene(self, machine: Pose, pod: Pose, seed: int | None = None) -> Scene:
        """The scene with the machine and the pod at these poses (``pod`` at its base [m]).

        The holder and the (open) lid follow from the machine.
        """
        lid = Pose(np.array([HINGE[0], 0.0, HINGE[1]]), _LID_OPEN_ROTATION) @ _LID_CENTRE
        return Scene(
            self.spec.name,
            {
                "coffee_machine": machine,
                "pod_holder": machine @ Pose.from_position([0.0, 0.0, FLOOR]),
                "lid": machine @ lid,
                "coffee_pod": pod @ Pose.from_position([0.0, 0.0, POD_HALF_HEIGHT]),
            },
            params={"distribution": self.distribution},
            seed=seed,
        )

    def apply_scene(self, scene: Scene) -> None:
        """Place the machine and the pod; open the lid."""
        machine = scene.object_poses["coffee_machine"]
        self.set_fixture_pose("coffee_machine", machine)
        self.set_free_pose("coffee_pod", scene.object_poses["coffee_pod"])
        self.set_joint_position("lid_hinge", LID_OPEN)

    def object_poses(self) -> dict[str, Pose]:
        """Machine, holder (its floor centre), lid (its plate's centre: it moves as it shuts)."""
        poses = {name: self.body_pose(name) for name in ("coffee_machine", "pod_holder")}
        poses["lid"] = self.body_pose("lid") @ _LID_CENTRE
        poses["coffee_pod"] = self.body_pose("coffee_pod")
        return poses

    def success_report(self) -> dict[str, bool]:
        """The pod sits in the holder (centred, down on the floor) and the lid is closed."""
        pod = relative_pose(self.body_pose("pod_holder"), self.body_pose("coffee_pod"))
        centred = bool(np.linalg.norm(pod.position[:2]) < POD_IN_TOLERANCE)
        down = bool(pod.position[2] < POD_HALF_HEIGHT + 0.012)
        return {
            "pod_in_holder": centred and down,
            "lid_closed": self.joint_position("lid_hinge") < LID_CLOSED,
        }


class CoffeeD1(Coffee):
    """Coffee with ``d1`` scenes: the machine moves and turns by up to 30°, the pod too."""

    spec = task_spec("coffee-d1")
    distribution = "d1"
