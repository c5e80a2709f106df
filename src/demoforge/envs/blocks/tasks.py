"""The four block tasks, with tight success thresholds.

panda-gym's own Stack test passes with both blocks on the table; ours does not:

- a block is *at* its goal when its centre is within ``GOAL_TOLERANCE`` (2 cm, half a block)
  of the goal ghost's centre, in 3D;
- a stacked block counts only when the robot no longer touches it and it is at rest
  (speed below ``REST_SPEED``), so a stack held up by the gripper is not a stack.
"""

from __future__ import annotations

import numpy as np

from demoforge.core import Pose, Scene
from demoforge.core.seeding import np_random
from demoforge.envs.blocks.world import BLOCK_SIZE, BLUE, GREEN, BlockWorld
from demoforge.envs.registry import task_spec

GOAL_TOLERANCE = 0.02  # [m]
REST_SPEED = 0.05  # [m/s]
XY_RANGE = 0.15  # [m] blocks and goals are drawn from [-XY_RANGE, XY_RANGE]^2
MIN_BLOCK_SEPARATION = 0.1  # [m] between block centres, in xy
MIN_GOAL_CLEARANCE = 0.08  # [m] between a block and the goal, in xy: never already solved
AIR_GOAL_PROBABILITY = 0.7  # panda-gym's pick-and-place: 30% of goals lie on the table
AIR_GOAL_HEIGHT = 0.2  # [m] highest goal above the table-top block height
# [m] a walking block's random step per physics time step (2 ms; 20 to a control step), as
# the paper says "0.4 mm in a random direction each timestep": about 1.8 mm per control step
# and 2.4 cm over a 180-step episode (at 0.4 mm per control step the blocks drift only 5 mm,
# and an open-loop plan barely notices, unlike the paper's 14% feed-forward success).
WALK_STEP = 0.0004
LIFT_HEIGHT = BLOCK_SIZE / 2 + 0.01  # [m] above this a block counts as picked up


def _sample_xy(rng: np.random.Generator, avoid: list[np.ndarray], clearance: float) -> np.ndarray:
    """A point of the square that keeps ``clearance`` from every point in ``avoid``."""
    for _ in range(1000):
        xy = rng.uniform(-XY_RANGE, XY_RANGE, size=2)
        if all(np.linalg.norm(xy - other) >= clearance for other in avoid):
            return xy
    raise RuntimeError("could not place a block: the clearances leave no room")  # pragma: no cover


def _on_table(xy: np.ndarray) -> Pose:
    return Pose.from_position([xy[0], xy[1], BLOCK_SIZE / 2])


class PickPlaceEnv(BlockWorld):
    """The green block onto the blue highlighted region, which may be in the air."""

    spec = task_spec("pick-place")

    def _build_bodies(self) -> None:
        self.create_block("green_block", GREEN, ghost=False)
        self.create_block("goal_ghost", BLUE, ghost=True)

    def sample_scene(self, rng: np.random.Generator, seed: int | None) -> Scene:
        """Block and goal apart; 70% of goals in the air, as in panda-gym."""
        goal_xy = _sample_xy(rng, [], 0.0)
        block_xy = _sample_xy(rng, [goal_xy], MIN_GOAL_CLEARANCE)
        lift = rng.uniform(0.0, AIR_GOAL_HEIGHT) if rng.random() < AIR_GOAL_PROBABILITY else 0.0
        goal = Pose.from_position([goal_xy[0], goal_xy[1], BLOCK_SIZE / 2 + lift])
        return Scene(
            self.spec.name, {"green_block": _on_table(block_xy), "goal_region": goal}, seed=seed
        )

    def _apply_scene(self, scene: Scene) -> None:
        self.set_body_pose("green_block", scene.object_poses["green_block"])
        self.set_body_pose("goal_ghost", scene.object_poses["goal_region"])

    def _object_poses(self) -> dict[str, Pose]:
        return {
            "green_block": self.body_pose("green_block"),
            "goal_region": self.body_pose("goal_ghost"),
        }

    def success_report(self) -> dict[str, bool]:
        """Green block centre within 2 cm of the goal's (it may still be held)."""
        error = self.body_pose("green_block").position - self.body_pose("goal_ghost").position
        return {"green_block_at_goal": bool(np.linalg.norm(error) < GOAL_TOLERANCE)}


class StackEnv(BlockWorld):
    """Blue block in the highlighted region, green block on top of it."""

    spec = task_spec("stack")

    def _build_bodies(self) -> None:
        self.create_block("blue_block", BLUE, ghost=False)
        self.create_block("green_block", GREEN, ghost=False)
        self.create_block("ghost_bottom", BLUE, ghost=True)
        self.create_block("ghost_top", GREEN, ghost=True)

    def _draw_flip(self, rng: np.random.Generator) -> bool:
        return False

    def sample_scene(self, rng: np.random.Generator, seed: int | None) -> Scene:
        """Both blocks on the table, apart from each other and from the goal."""
        goal_xy = _sample_xy(rng, [], 0.0)
        blue_xy = _sample_xy(rng, [goal_xy], MIN_GOAL_CLEARANCE)
        green_xy = _sample_xy(rng, [goal_xy, blue_xy], MIN_BLOCK_SEPARATION)
        return Scene(
            self.spec.name,
            {
                "blue_block": _on_table(blue_xy),
                "green_block": _on_table(green_xy),
                "goal_region": _on_table(goal_xy),
            },
            params=self._scene_params(rng),
            seed=seed,
        )

    def _scene_params(self, rng: np.random.Generator) -> dict[str, bool | int]:
        return {"flipped": self._draw_flip(rng)}

    def order(self) -> tuple[str, str]:
        """(bottom block, top block) for the current scene."""
        bottom, top, _ = self.spec.objects_by_role(self.scene.params)
        return bottom, top

    def _apply_scene(self, scene: Scene) -> None:
        self._scene = scene
        bottom, top = self.order()
        colours = {"blue_block": BLUE, "green_block": GREEN}
        goal = scene.object_poses["goal_region"]
        self.set_body_pose("blue_block", scene.object_poses["blue_block"])
        self.set_body_pose("green_block", scene.object_poses["green_block"])
        self.set_body_pose("ghost_bottom", goal)
        self.set_body_pose("ghost_top", Pose.from_position(goal.position + [0.0, 0.0, BLOCK_SIZE]))
        client = self.sim.physics_client
        for ghost, block in (("ghost_bottom", bottom), ("ghost_top", top)):
            client.changeVisualShape(
                self.sim._bodies_idx[ghost], -1, rgbaColor=[*colours[block], 0.3]
            )

    def _object_poses(self) -> dict[str, Pose]:
        return {
            "blue_block": self.body_pose("blue_block"),
            "green_block": self.body_pose("green_block"),
            "goal_region": self.body_pose("ghost_bottom"),
        }

    def success_report(self) -> dict[str, bool]:
        """Each block at its ghost, released and at rest."""
        bottom, top = self.order()
        report = {}
        for block, ghost in ((bottom, "ghost_bottom"), (top, "ghost_top")):
            error = self.body_pose(block).position - self.body_pose(ghost).position
            report[f"{block}_at_goal"] = bool(np.linalg.norm(error) < GOAL_TOLERANCE)
            report[f"{block}_released"] = (
                not self.touching_robot(block) and self.body_speed(block) < REST_SPEED
            )
        return report


class StackFlippedEnv(StackEnv):
    """As stack, but in half of the episodes the ghosts swap colours and the order flips.

    The only cue is visual: the low-dim state (object poses) is the same either way.
    """

    spec = task_spec("stack-flipped")

    def _draw_flip(self, rng: np.random.Generator) -> bool:
        return bool(rng.random() < 0.5)


class StackWalkingEnv(StackEnv):
    """As stack, but blocks on the ground take a random 0.4 mm step every physics step.

    A block stops for good once the robot touches it or lifts it.
    """

    spec = task_spec("stack-walking")

    def _scene_params(self, rng: np.random.Generator) -> dict[str, bool | int]:
        return {"flipped": False, "walk_seed": int(rng.integers(2**31))}

    def _apply_scene(self, scene: Scene) -> None:
        super()._apply_scene(scene)
        self._walk_rng = np_random(int(scene.params.get("walk_seed", 0)))
        self._stopped = {"blue_block": False, "green_block": False}

    def _after_step(self) -> None:
        for block in ("blue_block", "green_block"):
            pose = self.body_pose(block)
            if self._stopped[block] or pose.position[2] > LIFT_HEIGHT or self.touching_robot(block):
                self._stopped[block] = True
                continue
            # The physics steps of this control step's walk, applied at its end.
            angles = self._walk_rng.uniform(0.0, 2 * np.pi, size=self.sim.n_substeps)
            step = WALK_STEP * np.array([np.cos(angles).sum(), np.sin(angles).sum(), 0.0])
            self.set_body_pose(block, Pose(pose.position + step, pose.rotation))
