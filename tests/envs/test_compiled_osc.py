"""The compiled control loop against robosuite's own: the same settings, the same trajectories.

Real MuJoCo rollouts of the scripted experts, recorded on robosuite's Python controller and
re-executed on the compiled one from the same scene; skipped without the ``robosuite`` extra.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

pytest.importorskip("robosuite")

from robosuite.macros import SIMULATION_TIMESTEP  # noqa: E402

from demoforge.core import Demo  # noqa: E402
from demoforge.data.sources import record_expert_demo, replay_demo  # noqa: E402
from demoforge.envs import TaskEnv, make_env  # noqa: E402


@contextmanager
def _pair(task: str, arm: str | None = None) -> Iterator[tuple[TaskEnv, TaskEnv]]:
    """The task on robosuite's control loop and on the compiled one."""
    old, new = (
        make_env(task, arm=arm, render_on_reset=False, control_loop=loop)
        for loop in ("robosuite", "compiled")
    )
    try:
        yield old, new
    finally:
        old.close()
        new.close()


@pytest.fixture(scope="module")
def coffee() -> Iterator[tuple[TaskEnv, TaskEnv]]:
    with _pair("coffee") as pair:
        yield pair


def _states(env: TaskEnv, demo: Demo) -> tuple[np.ndarray, bool]:
    """Every control step's joint positions (arm, gripper, objects) and the success."""
    env.reset_to(demo.scene)
    states = []
    for action in demo.actions:
        env.step(action)
        states.append(env.sim.data.qpos.copy())  # type: ignore[attr-defined]
    return np.array(states), env.is_success()


def _same_episode(task: str, arm: str | None = None, seed: int = 0) -> None:
    with _pair(task, arm) as (old, new):
        demo = record_expert_demo(old, seed, images=False)
        old_states, old_success = _states(old, demo)
        new_states, new_success = _states(new, demo)
        np.testing.assert_array_equal(new_states, old_states)
        assert new_success == old_success == demo.success
        replayed = replay_demo(new, demo)  # the demo's own record, observation for observation
        np.testing.assert_array_equal(replayed.eef_poses, demo.eef_poses)
        for name in demo.object_names:
            np.testing.assert_array_equal(replayed.object_poses[name], demo.object_poses[name])


def test_an_expert_episode_is_the_same_bit_for_bit() -> None:
    _same_episode("coffee")


@pytest.mark.slow
@pytest.mark.parametrize(
    ("task", "arm"),
    [(t, None) for t in ("coffee-d1", "mug-cleanup", "mug-cleanup-d1", "kitchen", "kitchen-d1")]
    + [("coffee", "UR5e"), ("mug-cleanup", "IIWA")],  # a 6-joint arm; a 7-joint one not a Panda
)
def test_every_task_and_arm_is_the_same_bit_for_bit(task: str, arm: str | None) -> None:
    _same_episode(task, arm)


OPTIONS = ("timestep", "integrator", "cone", "solver", "iterations", "tolerance", "impratio",
           "noslip_iterations", "gravity", "disableflags", "enableflags")  # fmt: skip
MODEL_FIELDS = ("geom_friction", "geom_solref", "geom_solimp", "geom_condim", "geom_margin",
                "actuator_ctrlrange", "actuator_gainprm", "actuator_biasprm")  # fmt: skip


def test_both_loops_run_the_same_physics(coffee: tuple[TaskEnv, TaskEnv]) -> None:
    old, new = coffee
    for env in (old, new):
        env.reset(0)
    old_sim, new_sim = old.sim, new.sim  # type: ignore[attr-defined]
    for field in OPTIONS:  # the timestep, the solver and its contact settings
        assert np.array_equal(getattr(old_sim.model.opt, field), getattr(new_sim.model.opt, field))
    for field in MODEL_FIELDS:
        np.testing.assert_array_equal(getattr(old_sim.model, field), getattr(new_sim.model, field))
    assert new_sim.model.opt.timestep == SIMULATION_TIMESTEP  # robosuite's own
    # the controller's gains and the substeps: a control step is the task's 50 ms (20 Hz) in
    # 2 ms physics steps
    old_arm = old._robot.part_controllers["right"]  # type: ignore[attr-defined]
    new_arm = new._robot.part_controllers["right"]  # type: ignore[attr-defined]
    np.testing.assert_array_equal(new_arm.kp, old_arm.kp)
    np.testing.assert_array_equal(new_arm.kd, old_arm.kd)
    assert new_arm.kp[0] == new.stiffness  # type: ignore[attr-defined]
    goal = np.concatenate([new.observe(render=False).eef_pose.as_pos_quat(), [-1.0]])  # type: ignore[attr-defined]
    for env, sim in ((old, old_sim), (new, new_sim)):
        before = sim.data.time
        env.step(goal)
        env.step(goal)  # the second: the first after a reset is robosuite's own on both
        assert sim.data.time - before == pytest.approx(2 * new.spec.control_period, abs=1e-12)
    assert new.spec.control_period == 0.05  # MimicGen's 20 Hz


def test_an_unsupported_controller_setting_is_refused_in_one_line(
    coffee: tuple[TaskEnv, TaskEnv],
) -> None:
    _, new = coffee
    obs = new.reset(0)
    goal = np.concatenate([obs.eef_pose.as_pos_quat(), [-1.0]])
    new.step(goal)
    arm = new._robot.part_controllers["right"]  # type: ignore[attr-defined]
    arm.input_type = "delta"
    with pytest.raises(ValueError, match=r"this env has input_type='delta'") as caught:
        new.step(goal)
    assert "\n" not in str(caught.value)
    new.reset(0)  # robosuite builds its controllers anew: the loop checks and runs again
    new.step(goal)
    new.step(goal)


def test_an_unknown_control_loop_is_refused() -> None:
    with pytest.raises(ValueError, match="control_loop must be one of"):
        make_env("coffee", control_loop="fast")


def test_a_mujoco_without_its_c_library_names_the_way_out(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from demoforge.envs.robosuite_tasks import compiled_osc
    from demoforge.errors import DependencyNotInstalled

    monkeypatch.setattr(compiled_osc, "_LIBRARY", None)
    with pytest.raises(DependencyNotInstalled, match="control_loop='robosuite'"):
        make_env("coffee", render_on_reset=False)
    make_env("coffee", render_on_reset=False, control_loop="robosuite").close()
