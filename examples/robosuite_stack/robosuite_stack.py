"""robosuite's own ``Stack`` environment as a demoforge task, from outside demoforge.

The model for your own task. A task is one :class:`~demoforge.envs.base.TaskSpec` and an env
class with four duties, each a few lines here:

- object poses: :meth:`RobosuiteStack.observe` reads the cubes' bodies;
- EE control: :meth:`RobosuiteStack.step` turns an absolute EE goal (position, quaternion
  ``xyzw``, gripper in [-1, 1]) into robosuite's absolute OSC_POSE action;
- the success check: robosuite's own ``_check_success``;
- a source demo: :func:`stack_expert`, a scripted motion demoforge records with
  ``demoforge record`` (an imported trajectory works too: ``--from-trajectory``).

Install it (``pip install -e examples/robosuite_stack``) and its entry point registers the
task as ``robosuite-stack``; or name it without installing, as ``--task
robosuite_stack:SPEC`` with this folder on ``PYTHONPATH``. ``demoforge.envs.checker`` says
what a task still lacks.
"""

from __future__ import annotations

import logging

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Observation, Pose, Scene
from demoforge.core.demo import GRIPPER_CLOSED, GRIPPER_OPEN
from demoforge.core.hand_spec import MIMICGEN_OFFSET, Event, ExpertSpec, Mark
from demoforge.envs.base import SceneEpisodes, TaskSpec, Workspace
from demoforge.envs.experts.motion import ScriptedExpert, Segment, Target
from demoforge.envs.quiet import c_output_silenced

with c_output_silenced():  # robosuite greets with warnings about optional extras
    import robosuite
    from robosuite.controllers import load_composite_controller_config
logging.getLogger("robosuite_logs").setLevel(logging.ERROR)

TABLE_TOP = 0.8  # [m] robosuite's table_offset z
HALF = {"cubeA": 0.02, "cubeB": 0.025}  # [m] half sizes of robosuite's cubes

SPEC = TaskSpec(
    name="robosuite-stack",
    description="Pick up the red cube and stack it on top of the green cube.",
    object_names=("cubeA", "cubeB"),
    step_budget=250,
    workspace=Workspace(low=(-0.3, -0.3, TABLE_TOP), high=(0.25, 0.3, 1.25)),
    entry_point="robosuite_stack:RobosuiteStack",
    simulator="robosuite",
    expert="robosuite_stack:stack_expert",
    # the baselines' hand annotation, as MimicGen's Stack: grasp A (A's frame), place on B
    hand_spec=ExpertSpec(
        subtask_ends=(Mark(Event.CLOSE, "cubeA", 1, MIMICGEN_OFFSET), Mark(Event.END, "cubeB")),
        anchors=(Mark(Event.CLOSE, "cubeA"), Mark(Event.OPEN, "cubeB"), Mark(Event.END, "cubeB")),
    ),
)


def _controller() -> dict[str, object]:
    """The BASIC controller of robosuite with its arm on absolute world-frame OSC_POSE."""
    config = load_composite_controller_config(controller="BASIC")
    arm = config["body_parts"]["right"]
    arm.update(input_type="absolute", input_ref_frame="world", kp=300.0)
    config["body_parts"] = {"right": arm}
    return dict(config)


class RobosuiteStack(SceneEpisodes):
    """``robosuite.make("Stack")`` behind demoforge's ``TaskEnv`` protocol."""

    spec = SPEC

    def __init__(
        self,
        *,
        render_on_reset: bool = True,
        render_every_step: bool = False,
        image_size: tuple[int, int] = (128, 128),
    ) -> None:
        self.render_on_reset, self.render_every_step = render_on_reset, render_every_step
        self.image_size = image_size
        self.env = robosuite.make(
            "Stack", robots="Panda", controller_configs=_controller(), has_renderer=False,
            has_offscreen_renderer=True, use_camera_obs=False, use_object_obs=False,
            control_freq=25, horizon=10**9, ignore_done=True, hard_reset=False,
            initialization_noise=None,
        )  # fmt: skip
        self.sim = self.env.sim
        self._step = 0

    def sample_scene(self, rng: np.random.Generator, seed: int | None) -> Scene:
        """The cubes apart on the table (robosuite's ranges), each turned a little."""
        while True:
            a, b = rng.uniform(-0.08, 0.08, size=(2, 2))
            if np.linalg.norm(a - b) > 0.08:
                break
        poses = {
            name: Pose(np.array([*xy, TABLE_TOP + HALF[name]]),
                       Rotation.from_euler("z", rng.uniform(-0.3, 0.3)))
            for name, xy in (("cubeA", a), ("cubeB", b))
        }  # fmt: skip
        return Scene(self.spec.name, poses, seed=seed)

    def reset_to(self, scene: Scene) -> Observation:
        """Reset robosuite, then put the cubes where ``scene`` says, at rest."""
        self.spec.check_scene(scene)
        self.env.reset()
        for name in self.spec.object_names:
            pose = scene.object_poses[name]
            self.sim.data.set_joint_qpos(f"{name}_joint0", pose.as_pos_quat(scalar_first=True))
            self.sim.data.set_joint_qvel(f"{name}_joint0", np.zeros(6))
        self.sim.forward()
        self._scene, self._step = scene, 0
        return self.observe(render=self.render_on_reset)

    def step(self, action: ArrayLike) -> Observation:
        """One control step (40 ms) toward the absolute EE goal ``action``."""
        goal = np.asarray(action, dtype=np.float64)
        rotvec = Rotation.from_quat(goal[3:7]).as_rotvec()
        position = self.spec.workspace.clip(goal[:3])
        self.env.step(np.concatenate([position, rotvec, [np.clip(goal[7], -1.0, 1.0)]]))
        self.sim.forward()
        self._step += 1
        return self.observe(render=self.render_every_step)

    def is_success(self) -> bool:
        """The check of robosuite itself: A on B, and the gripper let go."""
        return bool(self.env._check_success())

    def success_report(self) -> dict[str, bool]:
        """The one criterion."""
        return {"stacked": self.is_success()}

    def render(self, camera: str = "overview") -> NDArray[np.uint8]:
        """The ``agentview`` camera of robosuite, as the task's ``overview``."""
        width, height = self.image_size
        image = self.sim.render(width=width, height=height, camera_name="agentview")
        return np.ascontiguousarray(image[::-1], dtype=np.uint8)  # OpenGL rows run bottom-up

    def close(self) -> None:
        """Release the simulator."""
        self.env.close()

    def observe(self, *, render: bool) -> Observation:
        """The EE's grip site, the finger opening and the cubes' poses (world frame)."""
        robot, data, model = self.env.robots[0], self.sim.data, self.sim.model
        site = robot.eef_site_id["right"]
        eef = Pose(np.array(data.site_xpos[site]),
                   Rotation.from_matrix(np.array(data.site_xmat[site]).reshape(3, 3)))  # fmt: skip
        fingers = data.qpos[robot._ref_gripper_joint_pos_indexes["right"]]
        cubes = {}
        for name in self.spec.object_names:
            body = model.body_name2id(f"{name}_main")
            cubes[name] = Pose.from_pos_quat(
                np.concatenate([data.xpos[body], data.xquat[body]]), scalar_first=True
            )
        images = {"overview": self.render()} if render else {}
        return Observation(self._step, eef, float(fingers[0] - fingers[1]), cubes, images)


def stack_expert(scene: Scene, first: Observation, rng: np.random.Generator) -> ScriptedExpert:
    """Above A, down, close, lift, over B, down onto it, open, up: with human timing."""

    def at(name: str, dz: float) -> Target:
        return lambda obs: obs.object_poses[name].position + np.array([0.0, 0.0, dz])

    on_b = HALF["cubeA"] + HALF["cubeB"] + 0.004  # A's centre over B's, released just above
    segments = [
        Segment(at("cubeA", 0.08)),
        Segment(at("cubeA", 0.0)),
        Segment(None, gripper=GRIPPER_CLOSED, hold_steps=8),
        Segment(at("cubeB", on_b + 0.08), gripper=GRIPPER_CLOSED),
        Segment(at("cubeB", on_b), gripper=GRIPPER_CLOSED),
        Segment(None, gripper=GRIPPER_OPEN, hold_steps=8),
        Segment(at("cubeB", on_b + 0.08)),
    ]
    return ScriptedExpert(segments, first.eef_pose.as_quat(), rng)
