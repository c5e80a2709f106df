"""Kitchen, to MimicGen's definition: stove on, pot onto it, bread in, pot served, stove off.

Sizes, the switch's joint, placement ranges and the success check are MimicGen's
(``mimicgen/envs/robosuite/kitchen.py``) and those of the robosuite-task-zoo kitchen it
derives from (``KitchenEnv``; the stove, button and pot under ``models/kitchen/``; the bread a
robosuite box; MimicGen's own serving region); benchmarks/results/robosuite-fidelity.md lists
each with its source. The bodies are ours, from primitives: the pot is the task zoo's own
boxes (a floor, four walls, a handle on top of each long wall); the stove's burner plate, a
mesh drawn only, is a disc of the radius of its "burner on" mark.

Frames are MimicGen's body frames: the stove's and the button's origins 5 mm under the
table top (their bases sink into it), the serving region's 22 mm under it (its plate lies on
the table), the pot's 2.5 mm over its underside, the bread's at its centre. The switch is a
lever on a hinge along the button's x, with a round pad on top; the stove is on while the
hinge is at 0 rad or more (MimicGen's ``buttons_on``) and starts at −0.3 rad, off. The button
is turned by π, so pushing the pad toward world +y turns the stove on.

Success needs history, kept in a :class:`KitchenStory` advanced every control step: the
stove must have been on while the pot's floor touched the burner and the bread the pot.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from demoforge.core import Pose, Scene
from demoforge.envs.registry import task_spec
from demoforge.envs.robosuite_tasks import mjcf
from demoforge.envs.robosuite_tasks.world import TABLE_TOP, SuiteTask, yaw_pose
from demoforge.errors import SceneError

# MimicGen's kitchen places things about its own table's centre, 0.46 m in front of the
# Panda's base (a 1 m long table at x = −0.2); the shared table's centre is 0.56 m in front,
# so its ranges move 0.1 m toward the robot and everything lies where it did from the arm.
TABLE_SHIFT = -0.1  # [m] along x
FIXTURE_Z = -0.005  # [m] stove and button origins over the table top (MimicGen's 0.895 on 0.9)
SERVING_Z = -0.022  # [m] the serving region's origin over the table top (0.878)

STOVE_HALF = (0.095, 0.095, 0.02)  # [m] the stove's base
BURNER_HALF = (0.095, 0.095, 0.0005)  # [m] the burner's collision plate, over the base
BURNER_Z = 0.022  # [m] its centre over the stove's origin
BURNER_RADIUS = 0.0625  # [m] the "burner on" mark
BUTTON_RADIUS, BUTTON_HALF_HEIGHT = 0.04, 0.02  # [m] the button's base, a cylinder
HINGE_Z = 0.03  # [m] the switch's hinge over the button's origin
LEVER_HALF, LEVER_Z = (0.025, 0.007, 0.025), 0.05  # [m] the switch's lever, its centre
PAD_RADIUS, PAD_HALF, PAD_Z = 0.0325, 0.0125, 0.08  # [m] the pad on the lever, axis along y
SWITCH_RANGE = 0.3  # [rad] the hinge turns in [−range, range]
SWITCH_ON = 0.0  # [rad] at or over this the stove is on
SWITCH_DAMPING, SWITCH_FRICTION = 0.1, 0.1  # [N·m·s/rad], [N·m]
SWITCH_MASS = 0.243455  # [kg], its centre and principal inertia [kg·m²] as the button's XML
SWITCH_COM = (0.0296816, -0.00152345, 0.0)  # [m] over the button's origin
SWITCH_INERTIA = (0.0913751, 0.0521615, 0.043714)
SWITCH_AXES = Rotation.from_quat((0.701072, 0.0, 0.0, 0.713091), scalar_first=True)
POT_FLOOR_HALF, POT_FLOOR_Z = (0.043, 0.053, 0.005), 0.0025  # [m]
POT_LONG_WALL, POT_SHORT_WALL = (0.057, 0.007, 0.035), (0.007, 0.053, 0.035)  # [m] halves
POT_WALL_AT = (0.05, 0.06, 0.0325)  # [m] short walls' x, long walls' y, all walls' z
POT_HANDLE_HALF, POT_HANDLE_Z = (0.0275, 0.007, 0.01), 0.077  # [m] on the long walls' tops
POT_BOTTOM = POT_WALL_AT[2] - POT_LONG_WALL[2]  # [m] the underside, pot frame
POT_RIM = POT_WALL_AT[2] + POT_LONG_WALL[2]  # [m] the walls' top, pot frame
POT_DENSITY = 1000.0  # [kg/m³]
POT_CONTACT = 'friction="0.005 0.005 0.0001" solref="0.02 1"'
POT_FLOOR_CONTACT = 'friction="0.0005 0.005 0.0001" solref="0.02 1"'
BREAD_HALF, BREAD_DENSITY = (0.015, 0.025, 0.02), 500.0  # [m], [kg/m³]
FREE_DAMPING = 0.0005  # of the pot's and the bread's free joints
SERVING_HALF, SERVING_PLATE_Z = (0.07, 0.10, 0.001), 0.022  # [m] plate, over the origin
SERVED = (0.05, 0.10, 0.05)  # [m] most pot-to-serving-region offset, per axis, of a served pot

STOVE_COLOUR = (0.55, 0.55, 0.57, 1.0)
BURNER_OFF = (0.12, 0.12, 0.12, 1.0)
BURNER_ON = (1.0, 0.0, 0.0, 1.0)
SWITCH_COLOUR = (0.8, 0.8, 0.82, 1.0)
POT_COLOUR = (0.55, 0.57, 0.6, 1.0)
BREAD_COLOUR = (0.85, 0.62, 0.3, 1.0)
SERVING_COLOUR = (0.7, 0.15, 0.1, 1.0)

# MimicGen's placement ranges: x, y [m] about its table's centre, yaw [rad]; drawn in this
# order, each anew while it lies within the sum of its and an earlier one's horizontal radius
# of that one (robosuite's UniformRandomSampler; its height test holds for every pair here).
Placement = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
ORDER = ("bread", "pot", "stove", "button", "serving_region")
D0: dict[str, Placement] = {
    "bread": ((0.05, 0.08), (-0.18, -0.12), (-np.pi / 2, -np.pi / 2)),
    "pot": ((0.175, 0.18), (-0.15, -0.13), (-0.1, 0.1)),
    "stove": ((0.23, 0.23), (0.095, 0.095), (0.0, 0.0)),
    "button": ((0.06, 0.06), (0.10, 0.10), (np.pi, np.pi)),
    "serving_region": ((0.345, 0.345), (-0.15, -0.15), (0.0, 0.0)),
}
D1: dict[str, Placement] = {
    "bread": ((-0.2, 0.0), (-0.25, -0.05), (-np.pi / 2, np.pi / 2)),
    "pot": ((0.08, 0.18), (-0.2, -0.05), (-np.pi / 6, np.pi / 6)),
    "stove": ((0.06, 0.23), (0.095, 0.25), (0.0, 0.0)),
    "button": ((-0.2, 0.06), (0.05, 0.2), (np.pi, np.pi)),
    "serving_region": ((0.345, 0.345), (-0.2, -0.05), (0.0, 0.0)),
}
RADII = {  # [m] each one's horizontal radius for the sampler (MimicGen's, the task zoo's)
    "bread": float(np.hypot(BREAD_HALF[0], BREAD_HALF[1])),
    "pot": 0.015 * np.sqrt(2),
    "stove": 0.1,
    "button": 0.04,
    "serving_region": 0.123,
}
HEIGHTS = {  # [m] each one's origin over the table top, as placed
    "bread": BREAD_HALF[2],
    "pot": -POT_BOTTOM,
    "stove": FIXTURE_Z,
    "button": FIXTURE_Z,
    "serving_region": SERVING_Z,
}
TRIES = 5000  # draws of one object before the scene is given up (robosuite's)
FIXTURES = ("stove", "button", "serving_region")


@dataclass(frozen=True)
class KitchenStory:
    """What has happened so far in an episode: the stove's state and the cooking.

    ``stove_on`` is the stove's state; ``cooked`` whether the stove has been on while the
    pot's floor touched the burner and the bread touched the pot, at any step so far.
    """

    stove_on: bool = False
    cooked: bool = False

    def advance(self, switch_angle: float, cooking: bool) -> KitchenStory:
        """The story after a step that ends with the switch at ``switch_angle`` [rad].

        ``cooking``: the pot's floor touches the burner and the bread touches the pot.
        """
        on = switch_angle >= SWITCH_ON
        return KitchenStory(on, bool(self.cooked or (on and cooking)))


def switch_pad(angle: float) -> Pose:
    """The pad's centre in the button's frame, the switch at ``angle`` [rad], turned with it."""
    tilt = Rotation.from_euler("x", angle)
    return Pose(np.array([0.0, 0.0, HINGE_Z]) + tilt.apply([0.0, 0.0, PAD_Z - HINGE_Z]), tilt)


def _stove() -> str:
    base = mjcf.box("stove_base", (0, 0, 0), STOVE_HALF, STOVE_COLOUR)
    plate = mjcf.box("burner_plate", (0, 0, BURNER_Z), BURNER_HALF, STOVE_COLOUR)
    top = BURNER_Z + BURNER_HALF[2] + 0.0005
    mark = mjcf.cylinder("burner", (0, 0, top), BURNER_RADIUS, 0.0005, BURNER_OFF, collide=False)
    return mjcf.body("stove", (0, 0, 0), [base, plate, mark])


def _button() -> str:
    base = mjcf.cylinder("button_base", (0, 0, 0), BUTTON_RADIUS, BUTTON_HALF_HEIGHT, STOVE_COLOUR)
    hinge = np.array([0.0, 0.0, HINGE_Z])
    lever = mjcf.box("switch_lever", (0, 0, LEVER_Z - HINGE_Z), LEVER_HALF, SWITCH_COLOUR)
    pad = mjcf.cylinder(
        "switch_pad",
        (0, 0, PAD_Z - HINGE_Z),
        PAD_RADIUS,
        PAD_HALF,
        SWITCH_COLOUR,
        rotation=Rotation.from_euler("x", np.pi / 2),
    )
    inertia = mjcf.inertial(
        np.asarray(SWITCH_COM) - hinge, SWITCH_MASS, SWITCH_INERTIA, SWITCH_AXES
    )
    switch = mjcf.body(
        "switch",
        tuple(hinge),
        [inertia, lever, pad],
        joint=mjcf.hinge(
            "switch_hinge",
            (1, 0, 0),
            -SWITCH_RANGE,
            SWITCH_RANGE,
            damping=SWITCH_DAMPING,
            frictionloss=SWITCH_FRICTION,
        ),
    )
    return mjcf.body("button", (0, 0, 0), [base, switch])


def _pot() -> str:
    walls = f'density="{POT_DENSITY:.6g}" {POT_CONTACT}'
    x, y, z = POT_WALL_AT
    geoms = [
        mjcf.box(
            "pot_floor",
            (0, 0, POT_FLOOR_Z),
            POT_FLOOR_HALF,
            POT_COLOUR,
            extra=f'density="{POT_DENSITY:.6g}" {POT_FLOOR_CONTACT}',
        ),
        *[
            mjcf.box(f"pot_wall_{i}", at, half, POT_COLOUR, extra=walls)
            for i, (at, half) in enumerate(
                [
                    ((0, -y, z), POT_LONG_WALL),
                    ((0, y, z), POT_LONG_WALL),
                    ((x, 0, z), POT_SHORT_WALL),
                    ((-x, 0, z), POT_SHORT_WALL),
                ]
            )
        ],
        *[
            mjcf.box(
                f"pot_handle_{side}",
                (0, sy * y, POT_HANDLE_Z),
                POT_HANDLE_HALF,
                POT_COLOUR,
                extra=walls,
            )
            for side, sy in (("left", 1), ("right", -1))
        ],
    ]
    return mjcf.free_body("pot", geoms, damping=FREE_DAMPING)


def _bread() -> str:
    attrs = f'density="{BREAD_DENSITY:.6g}" friction="1 0.005 0.0001"'
    geom = mjcf.box("bread_geom", (0, 0, 0), BREAD_HALF, BREAD_COLOUR, extra=attrs)
    return mjcf.free_body("bread", [geom], damping=FREE_DAMPING)


def _serving_region() -> str:
    plate = mjcf.box(
        "serving_plate", (0, 0, SERVING_PLATE_Z), SERVING_HALF, SERVING_COLOUR, collide=False
    )
    return mjcf.body("serving_region", (0, 0, 0), [plate])


def pot_grip_point() -> Pose:
    """The centre of the pot's handle on its +y side, pot frame."""
    return Pose.from_position([0.0, POT_WALL_AT[1], POT_HANDLE_Z])


def burner_top(stove: Pose) -> Pose:
    """The centre of the burner plate's top, world frame, turned with the stove."""
    return stove @ Pose.from_position([0.0, 0.0, BURNER_Z + BURNER_HALF[2]])


def _draw(
    rng: np.random.Generator, name: str, placement: Placement, placed: Mapping[str, Pose]
) -> Pose:
    """``name`` drawn from ``placement`` until clear of everything ``placed`` (see D0)."""
    for _ in range(TRIES):
        x, y, yaw = (rng.uniform(low, high) for low, high in placement)
        at = np.array([x + TABLE_SHIFT, y])
        if all(
            np.linalg.norm(at - other.position[:2]) > RADII[name] + RADII[other_name]
            for other_name, other in placed.items()
        ):
            return yaw_pose(at[0], at[1], TABLE_TOP + HEIGHTS[name], yaw)
    raise SceneError(f"no place for the {name} clear of {sorted(placed)} in {TRIES} draws")


class Kitchen(SuiteTask):
    """Cook the bread in the pot on the stove, serve it, turn the stove off; ``d0`` scenes."""

    spec = task_spec("kitchen")
    # the plan validator boxes these; the pot is a container for it
    solid_objects = ("bread",)
    story = KitchenStory()

    def bodies(self) -> list[str]:
        """The stove, the button with its switch, the serving region, the pot, the bread."""
        return [
            _stove(),
            _button(),
            _serving_region(),
            _pot(),
            _bread(),
            mjcf.OVERVIEW_CAMERA,
        ]

    def sample_scene(self, rng: np.random.Generator, seed: int | None) -> Scene:
        """MimicGen's d0 (fixtures fixed, pot and bread in small ranges) or d1 ranges."""
        placements = D0 if self.distribution == "d0" else D1
        placed: dict[str, Pose] = {}
        for name in ORDER:
            placed[name] = _draw(rng, name, placements[name], placed)
        return self.make_scene(placed, seed)

    def make_scene(self, poses: Mapping[str, Pose], seed: int | None = None) -> Scene:
        """The scene with each object at its pose (its body frame, see the module)."""
        return Scene(
            self.spec.name,
            {name: poses[name] for name in self.spec.object_names},
            params={"distribution": self.distribution},
            seed=seed,
        )

    def apply_scene(self, scene: Scene) -> None:
        """Place the fixtures, the pot and the bread; switch the stove off."""
        for fixture in FIXTURES:
            self.set_fixture_pose(fixture, scene.object_poses[fixture])
        for name in ("pot", "bread"):
            self.set_free_pose(name, scene.object_poses[name])
        self.set_joint_position("switch_hinge", -SWITCH_RANGE)

    def object_poses(self) -> dict[str, Pose]:
        """Each object's body pose; the button's does not turn with its switch."""
        return {name: self.body_pose(name) for name in self.spec.object_names}

    # -- the story -------------------------------------------------------------------------
    def after_reset(self) -> None:
        """A new story, from the switch's state in the placed scene."""
        self.story = KitchenStory().advance(self.joint_position("switch_hinge"), False)
        self._show_burner()

    def after_step(self) -> None:
        """Advance the story by what this step ended with."""
        was_on = self.story.stove_on
        cooking = self.pot_on_burner() and self.bread_in_pot()
        self.story = self.story.advance(self.joint_position("switch_hinge"), cooking)
        if self.story.stove_on != was_on:
            self._show_burner()

    def _show_burner(self) -> None:
        """Colour the burner by the stove's state, so the overview image shows it."""
        geom = self.sim.model.geom_name2id("burner_vis")
        self.sim.model.geom_rgba[geom] = BURNER_ON if self.story.stove_on else BURNER_OFF

    def _touching(self, first: set[int], second: set[int]) -> bool:
        """Whether a geom of ``first`` touches one of ``second`` (geom ids)."""
        data = self.sim.data
        for contact in data.contact[: data.ncon]:
            pair = (contact.geom1, contact.geom2)
            if (pair[0] in first and pair[1] in second) or (pair[1] in first and pair[0] in second):
                return True
        return False

    def _geoms(self, body: str) -> set[int]:
        model = self.sim.model
        return set(np.flatnonzero(model.geom_bodyid == model.body_name2id(body)).tolist())

    def pot_on_burner(self) -> bool:
        """The pot's floor touches the burner plate (MimicGen's contact test)."""
        model = self.sim.model
        floor, plate = model.geom_name2id("pot_floor"), model.geom_name2id("burner_plate")
        return self._touching({floor}, {plate})

    def bread_in_pot(self) -> bool:
        """The bread touches the pot, anywhere (MimicGen's contact test)."""
        return self._touching(self._geoms("bread"), self._geoms("pot"))

    def pot_served(self) -> bool:
        """The pot's origin within :data:`SERVED` of the serving region's, on every axis."""
        offset = self.body_pose("serving_region").position - self.body_pose("pot").position
        return bool(np.all(np.abs(offset) < SERVED))

    def success_report(self) -> dict[str, bool]:
        """MimicGen's check: served, the stove off, the bread in the pot, and it was cooked."""
        return {
            "cooked": bool(self.story.cooked),
            "pot_served": self.pot_served(),
            "bread_in_pot": self.bread_in_pot(),
            "stove_off": not self.story.stove_on,
        }


class KitchenD1(Kitchen):
    """Kitchen with MimicGen's ``d1`` scenes: everything moves, the pot ±30°, the bread ±90°."""

    spec = task_spec("kitchen-d1")
    distribution = "d1"
