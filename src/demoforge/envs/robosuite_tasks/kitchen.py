"""Kitchen: stove on, pot onto the stove, bread into the pot, pot to the serving area, stove off.

The stove (a fixture) is a base plate carrying a burner disc and a rocker switch: a plate
on a hinge about the stove's y axis that stays where it is pushed. Pushing its far (+x)
end down turns the stove on, pushing its near end down turns it off; the task keeps that
toggle (with hysteresis) and the rest of the story in a :class:`KitchenStory` updated
every control step, since success needs history: the stove must have been on while the
pot with the bread sat on the burner. The pot is an open box with a box handle on its -x
side; the bread a small box; the serving area a marked square on the table.

Stove frame: origin on the table under the burner's centre, x pointing away from the robot,
z up. Pot frame: origin under the centre of its floor, its handle on the -x side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Pose, Scene
from demoforge.envs.registry import task_spec
from demoforge.envs.robosuite_tasks import mjcf
from demoforge.envs.robosuite_tasks.world import TABLE_TOP, SuiteTask, relative_pose, yaw_pose

BASE_HALF = (0.065, 0.1025, 0.01)  # [m] stove base plate
BASE_CENTRE_Y = -0.0375  # [m] the plate reaches past the burner to carry the switch
BURNER_RADIUS = 0.055  # [m]
BURNER_HALF_HEIGHT = 0.004  # [m]
BURNER_TOP = 2 * BASE_HALF[2] + 2 * BURNER_HALF_HEIGHT  # [m] above the table
SWITCH_AT = (-0.035, -0.115)  # [m] (x, y) of the switch's hinge, stove frame, near the robot
MOUNT_HALF = (0.018, 0.018, 0.005)  # [m] the block the switch sits on
HINGE_Z = 2 * BASE_HALF[2] + 2 * MOUNT_HALF[2] + 0.013  # [m] switch hinge above the table
ROCKER_HALF = (0.025, 0.014, 0.004)  # [m] the switch plate
SWITCH_RANGE = 0.3  # [rad] the switch turns in [-range, range]; +range is on
SWITCH_ON = 0.15  # [rad] pushed past this, an off stove turns on
SWITCH_OFF = -0.15  # [rad] pushed below this, an on stove turns off
SWITCH_DAMPING = 0.01  # [N·m·s/rad]
SWITCH_FRICTION = 0.01  # [N·m] holds the switch where it was pushed
SWITCH_ARMATURE = 2e-4  # [kg·m²] ~80x the plate's own inertia: a fist cannot make it chatter
PRESS_AT = 0.017  # [m] where along the switch plate (from the hinge) a push lands
POT_INNER = 0.04  # [m] half-width of the pot's inside
POT_WALL = 0.005  # [m]
POT_FLOOR = 0.008  # [m] floor thickness
POT_HEIGHT = 0.05  # [m] wall top above the pot's underside
POT_HANDLE_HALF = (0.02, 0.006, 0.012)  # [m] box handle, thin along the pot's y
POT_HANDLE_Z = 0.036  # [m] handle centre above the pot's underside
POT_GRIP = POT_INNER + POT_WALL + 2 * POT_HANDLE_HALF[0] - 0.012  # [m] grip from the pot axis
BREAD_HALF = (0.018, 0.014, 0.012)  # [m]
SERVING_HALF = 0.07  # [m] half-side of the serving square
POT_ON_BURNER = 0.03  # [m] most offset of the pot's centre from the burner's, in xy
POT_UPRIGHT = np.radians(15.0)  # [rad] most tilt of a pot that counts as upright

STOVE_COLOUR = (0.3, 0.3, 0.32, 1.0)
BURNER_OFF = (0.12, 0.12, 0.12, 1.0)
BURNER_ON = (0.95, 0.25, 0.05, 1.0)
SWITCH_COLOUR = (0.85, 0.85, 0.85, 1.0)
POT_COLOUR = (0.55, 0.57, 0.6, 1.0)
HANDLE_COLOUR = (0.15, 0.15, 0.15, 1.0)
BREAD_COLOUR = (0.85, 0.62, 0.3, 1.0)
SERVING_COLOUR = (0.2, 0.7, 0.3, 1.0)

Ranges = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
D0_STOVE = (0.06, -0.16, 0.0)  # x, y [m], yaw [rad]
D0_SERVING = (-0.17, -0.14, 0.0)
D0_POT: Ranges = ((-0.1, -0.04), (0.1, 0.16), (-np.pi / 18, np.pi / 18))  # x, y [m], yaw [rad]
D0_BREAD: Ranges = ((0.06, 0.12), (0.12, 0.18), (-np.pi / 18, np.pi / 18))
D1_STOVE: Ranges = ((0.02, 0.1), (-0.2, -0.12), (-np.pi / 6, np.pi / 6))
D1_SERVING: Ranges = ((-0.22, -0.14), (-0.2, -0.08), (-np.pi / 4, np.pi / 4))
D1_POT: Ranges = ((-0.14, 0.0), (0.06, 0.2), (-np.pi / 4, np.pi / 4))
D1_BREAD: Ranges = ((0.0, 0.14), (0.06, 0.22), (-np.pi / 2, np.pi / 2))
MIN_BREAD_CLEARANCE = 0.14  # [m] bread to pot centre, in xy
_BURNER = Pose.from_position([0.0, 0.0, BURNER_TOP])
_SWITCH = Pose.from_position([SWITCH_AT[0], SWITCH_AT[1], HINGE_Z])
_BREAD_CENTRE = Pose.from_position([0.0, 0.0, BREAD_HALF[2]])


@dataclass(frozen=True)
class KitchenStory:
    """What has happened so far in an episode: the toggle and the cooking.

    ``stove_on`` is the stove's state; ``cooked`` whether the stove has been on while the
    pot with the bread in it sat on the burner, at any step so far.
    """

    stove_on: bool = False
    cooked: bool = False

    def advance(self, switch_angle: float, pot_on_burner: bool, bread_in_pot: bool) -> KitchenStory:
        """The story after a step that ends with the switch at ``switch_angle`` [rad].

        Between the two thresholds the stove keeps its state (hysteresis), so a switch
        that wobbles around its middle does not flicker.
        """
        on = self.stove_on
        if switch_angle > SWITCH_ON:
            on = True
        elif switch_angle < SWITCH_OFF:
            on = False
        return KitchenStory(on, bool(self.cooked or (on and pot_on_burner and bread_in_pot)))


def switch_point(angle: float, side: float) -> NDArray[np.float64]:
    """Top of the switch plate at ``side`` · PRESS_AT along it, stove frame, at ``angle``.

    ``side`` +1 is the end that turns the stove on when pushed down, -1 the other.
    """
    local = np.array([side * PRESS_AT, 0.0, ROCKER_HALF[2]])
    return _SWITCH.position + Rotation.from_euler("y", angle).apply(local)


def _switch() -> str:
    mount = mjcf.box(
        "switch_mount",
        (0, 0, MOUNT_HALF[2] - (HINGE_Z - 2 * BASE_HALF[2])),
        MOUNT_HALF,
        STOVE_COLOUR,
    )
    pivot = mjcf.box(
        "switch_pivot", (0, 0, -0.006), (0.004, 0.01, 0.006), STOVE_COLOUR, collide=False
    )
    # A red mark where the "on" push lands, so the image shows which end turns the stove on.
    mark = mjcf.box(
        "switch_mark",
        (PRESS_AT, 0, ROCKER_HALF[2] + 0.0001),
        (0.006, 0.01, 0.0002),
        BURNER_ON,
        collide=False,
    )
    rocker = mjcf.body(
        "switch",
        (0, 0, 0),
        [mjcf.box("switch_plate", (0, 0, 0), ROCKER_HALF, SWITCH_COLOUR), mark],
        joint=mjcf.hinge(
            "switch_hinge",
            (0, 1, 0),
            -SWITCH_RANGE,
            SWITCH_RANGE,
            damping=SWITCH_DAMPING,
            frictionloss=SWITCH_FRICTION,
            armature=SWITCH_ARMATURE,
        ),
    )
    return mjcf.body("button", tuple(_SWITCH.position), [mount, pivot, rocker])


def _stove() -> str:
    base = mjcf.box("stove_base", (0, BASE_CENTRE_Y, BASE_HALF[2]), BASE_HALF, STOVE_COLOUR)
    burner = mjcf.cylinder(
        "burner",
        (0, 0, BURNER_TOP - BURNER_HALF_HEIGHT),
        BURNER_RADIUS,
        BURNER_HALF_HEIGHT,
        BURNER_OFF,
    )
    return mjcf.body("stove", (0, 0, TABLE_TOP), [base, burner, _switch()])


def _pot() -> str:
    attrs = mjcf.object_attrs(400.0)
    outer = POT_INNER + POT_WALL
    wall_half = (POT_HEIGHT - POT_FLOOR) / 2
    wall_z = POT_FLOOR + wall_half
    side = POT_INNER + POT_WALL / 2
    geoms = [
        mjcf.box(
            "pot_floor",
            (0, 0, POT_FLOOR / 2),
            (outer, outer, POT_FLOOR / 2),
            POT_COLOUR,
            extra=attrs,
        ),
        *[
            mjcf.box(
                f"pot_wall_{name}",
                (sx * side, sy * side, wall_z),
                (POT_WALL / 2 if sx else outer, POT_WALL / 2 if sy else outer, wall_half),
                POT_COLOUR,
                extra=attrs,
            )
            for name, sx, sy in (("back", 1, 0), ("front", -1, 0), ("left", 0, 1), ("right", 0, -1))
        ],
        mjcf.box(
            "pot_handle",
            (-outer - POT_HANDLE_HALF[0] + 0.002, 0, POT_HANDLE_Z),
            POT_HANDLE_HALF,
            HANDLE_COLOUR,
            extra=attrs,
        ),
    ]
    return mjcf.free_body("pot", geoms)


def _bread() -> str:
    geom = mjcf.box(
        "bread_geom", (0, 0, 0), BREAD_HALF, BREAD_COLOUR, extra=mjcf.object_attrs(300.0)
    )
    return mjcf.free_body("bread", [geom])


def _serving_region() -> str:
    mark = mjcf.box(
        "serving_mark",
        (0, 0, 0.0005),
        (SERVING_HALF, SERVING_HALF, 0.0005),
        SERVING_COLOUR,
        collide=False,
    )
    return mjcf.body("serving_region", (0, 0, TABLE_TOP), [mark])


def pot_grip_point() -> Pose:
    """Where the gripper holds the pot's handle, in the pot's frame (pot yaw = grip yaw)."""
    return Pose.from_position([-POT_GRIP, 0.0, POT_HANDLE_Z])


def burner_top(stove: Pose) -> Pose:
    """The centre of the burner's top, world frame, turned with the stove."""
    return stove @ _BURNER


def _draw(rng: np.random.Generator, ranges: Ranges) -> Pose:
    """A pose on the table drawn uniformly from ``(x range, y range, yaw range)``."""
    x, y, yaw = (rng.uniform(low, high) for low, high in ranges)
    return yaw_pose(x, y, TABLE_TOP, yaw)


def _outside(
    frame: Pose, half: tuple[float, float], point: NDArray[np.float64], margin: float
) -> bool:
    """Whether ``point`` lies outside the rectangle ``half`` of ``frame``, grown by ``margin``."""
    local = relative_pose(frame, Pose.from_position(point)).position
    return bool(np.any(np.abs(local[:2]) > np.asarray(half) + margin))


class Kitchen(SuiteTask):
    """Cook the bread in the pot on the stove, serve it, turn the stove off; ``d0`` scenes."""

    spec = task_spec("kitchen")
    # the plan validator boxes these; the pot is a container for it
    solid_objects = ("bread",)
    story = KitchenStory()

    def bodies(self) -> list[str]:
        """The stove with its switch, the serving area, the pot, the bread, the camera."""
        return [_stove(), _serving_region(), _pot(), _bread(), mjcf.OVERVIEW_CAMERA]

    def sample_scene(self, rng: np.random.Generator, seed: int | None) -> Scene:
        """d0: stove and serving area fixed, pot and bread in 6 cm squares, ±10°; d1: all move."""
        if self.distribution == "d0":
            stove, serving = (yaw_pose(x, y, TABLE_TOP, a) for x, y, a in (D0_STOVE, D0_SERVING))
            pot_ranges, bread_ranges = D0_POT, D0_BREAD
        else:
            stove = _draw(rng, D1_STOVE)
            base = stove @ Pose.from_position([0.0, BASE_CENTRE_Y, 0.0])
            for _ in range(1000):
                serving = _draw(rng, D1_SERVING)
                # Clear of the stove's plate even when the square is turned by 45°.
                if _outside(base, BASE_HALF[:2], serving.position, SERVING_HALF * np.sqrt(2)):
                    break
            pot_ranges, bread_ranges = D1_POT, D1_BREAD
        pot = _draw(rng, pot_ranges)
        for _ in range(1000):
            bread = _draw(rng, bread_ranges)
            if np.linalg.norm(bread.position[:2] - pot.position[:2]) >= MIN_BREAD_CLEARANCE:
                break
        return self.make_scene(stove, serving, pot, bread, seed)

    def make_scene(
        self, stove: Pose, serving: Pose, pot: Pose, bread: Pose, seed: int | None = None
    ) -> Scene:
        """The scene with everything at these poses (``pot`` and ``bread`` at their bases [m]).

        The switch starts off; its pose follows from the stove.
        """
        return Scene(
            self.spec.name,
            {
                "stove": stove,
                "button": stove @ _SWITCH,
                "serving_region": serving,
                "pot": pot,
                "bread": bread @ _BREAD_CENTRE,
            },
            params={"distribution": self.distribution},
            seed=seed,
        )

    def apply_scene(self, scene: Scene) -> None:
        """Place the stove (switched off), the serving area, the pot and the bread."""
        for fixture in ("stove", "serving_region"):
            self.set_fixture_pose(fixture, scene.object_poses[fixture])
        for name in ("pot", "bread"):
            self.set_free_pose(name, scene.object_poses[name])
        self.set_joint_position("switch_hinge", -SWITCH_RANGE)

    def object_poses(self) -> dict[str, Pose]:
        """Stove (origin under the burner), button, serving area, pot (its underside), bread.

        The button's pose is the switch's hinge, turned with the stove but not with the
        switch: a frame that moved as the switch flips would carry a retargeted push off
        the switch (its state is in the story and the image).
        """
        names = ("stove", "button", "serving_region", "pot", "bread")
        return {name: self.body_pose(name) for name in names}

    # -- the story -------------------------------------------------------------------------
    def after_reset(self) -> None:
        """A new story, from the switch's state in the placed scene."""
        self.story = KitchenStory().advance(self.joint_position("switch_hinge"), False, False)
        self._show_burner()

    def after_step(self) -> None:
        """Advance the story by what this step ended with."""
        was_on = self.story.stove_on
        self.story = self.story.advance(
            self.joint_position("switch_hinge"), self.pot_on_burner(), self.bread_in_pot()
        )
        if self.story.stove_on != was_on:
            self._show_burner()

    def _show_burner(self) -> None:
        """Colour the burner by the stove's state, so the overview image shows it."""
        geom = self.sim.model.geom_name2id("burner_vis")
        self.sim.model.geom_rgba[geom] = BURNER_ON if self.story.stove_on else BURNER_OFF

    def _pot_upright(self) -> bool:
        tilt = self.body_pose("pot").rotation.as_matrix()[2, 2]
        return bool(np.arccos(np.clip(tilt, -1.0, 1.0)) < POT_UPRIGHT)

    def pot_on_burner(self) -> bool:
        """The pot stands upright on the burner, near its centre."""
        pot = relative_pose(burner_top(self.body_pose("stove")), self.body_pose("pot"))
        near = bool(np.linalg.norm(pot.position[:2]) < POT_ON_BURNER)
        return near and abs(pot.position[2]) < 0.01 and self._pot_upright()

    def bread_in_pot(self) -> bool:
        """The bread lies inside the pot, between its walls and below their top."""
        bread = relative_pose(self.body_pose("pot"), self.body_pose("bread")).position
        inside = bool(np.all(np.abs(bread[:2]) < POT_INNER))
        return inside and bool(POT_FLOOR < bread[2] < POT_HEIGHT)

    def pot_served(self) -> bool:
        """The pot stands upright on the table, its centre inside the serving square."""
        pot = relative_pose(self.body_pose("serving_region"), self.body_pose("pot")).position
        inside = bool(np.all(np.abs(pot[:2]) < SERVING_HALF))
        return inside and abs(pot[2]) < 0.01 and self._pot_upright()

    def success_report(self) -> dict[str, bool]:
        """Served pot with the bread, the stove off, and it was on while they sat on it."""
        return {
            "cooked": bool(self.story.cooked),
            "pot_served": self.pot_served(),
            "bread_in_pot": self.bread_in_pot(),
            "stove_off": not self.story.stove_on,
        }


class KitchenD1(Kitchen):
    """Kitchen with ``d1`` scenes: stove and serving area move and turn, pot ±45°, bread ±90°."""

    spec = task_spec("kitchen-d1")
    distribution = "d1"
