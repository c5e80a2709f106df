"""The robosuite tasks through one env checker, plus what makes each task itself.

Real MuJoCo rollouts; skipped where the ``robosuite`` extra is not installed.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

pytest.importorskip("robosuite")

from demoforge.core import Pose, Scene  # noqa: E402
from demoforge.data.sources import env_kwargs_for, record_expert_demo, replay_demo  # noqa: E402
from demoforge.envs import TaskEnv, make_env, task_spec  # noqa: E402
from demoforge.envs.robosuite_tasks.coffee import (  # noqa: E402
    HOLDER_FLOOR,
    HOLDER_HALF_HEIGHT,
    HOLDER_RADII,
    LID_CLOSED,
    LID_OPEN,
    POD_HALF_HEIGHT,
    POD_RADIUS,
)
from demoforge.errors import SceneError  # noqa: E402

SUITE_TASKS = ["coffee", "coffee-d1", "mug-cleanup", "mug-cleanup-d1", "kitchen", "kitchen-d1"]
# What d1 moves and turns; MimicGen's kitchen d1 moves its stove but keeps its yaw.
FIXTURES = {"coffee": "coffee_machine", "mug-cleanup": "cabinet", "kitchen": "stove"}
D1_KEEPS_YAW = {"kitchen"}


@pytest.fixture(scope="module", params=SUITE_TASKS)
def env(request: pytest.FixtureRequest) -> Iterator[TaskEnv]:
    env = make_env(request.param)
    yield env
    env.close()


@pytest.fixture(scope="module")
def coffee() -> Iterator[TaskEnv]:
    env = make_env("coffee", render_on_reset=False)
    yield env
    env.close()


def test_env_checker(env: TaskEnv) -> None:
    spec = env.spec
    obs = env.reset(3)
    assert isinstance(env, TaskEnv)
    assert spec.simulator == "robosuite"
    assert set(obs.object_poses) == set(spec.object_names)
    image = obs.images["overview"]
    assert image.dtype == np.uint8 and image.shape == (128, 128, 3)
    assert image.std() > 5, "the overview image must show a scene, not a blank"
    assert spec.workspace.contains(obs.eef_pose.position)
    rng = np.random.default_rng(0)
    for _ in range(10):
        turn = Rotation.from_rotvec(rng.normal(0, 0.1, 3)) * obs.eef_pose.rotation
        goal = np.concatenate(
            [
                spec.workspace.clip(obs.eef_pose.position + rng.normal(0, 0.03, 3)),
                turn.as_quat(),
                [rng.uniform(-1, 1)],
            ]
        )
        obs = env.step(goal)
        assert np.all(np.isfinite(obs.eef_pose.position))
    assert obs.step == 10 and not obs.images
    with pytest.raises(ValueError, match="8 finite values"):
        env.step(np.full(8, np.nan))


def test_osc_pose_reaches_an_absolute_goal_with_its_orientation(env: TaskEnv) -> None:
    obs = env.reset(0)
    goal_rotation = Rotation.from_euler("z", 40, degrees=True) * obs.eef_pose.rotation
    goal = np.concatenate([[0.0, 0.1, 1.0], goal_rotation.as_quat(), [-1.0]])
    for _ in range(50):
        obs = env.step(goal)
    assert np.linalg.norm(obs.eef_pose.position - goal[:3]) < 0.01
    assert (obs.eef_pose.rotation * goal_rotation.inv()).magnitude() < np.radians(2)


def test_resets_are_reproducible_and_never_solved(env: TaskEnv) -> None:
    fixture = FIXTURES[env.spec.name.removesuffix("-d1")]
    yaws, places = [], []
    for seed in range(12):
        obs = env.reset(seed)
        assert not env.is_success(), f"seed {seed} starts solved"
        yaws.append(obs.object_poses[fixture].rotation.as_euler("xyz")[2])
        places.append(obs.object_poses[fixture].position[:2])
    if env.spec.extra["distribution"] == "d0":
        assert np.ptp(yaws) < 1e-9, "d0 keeps the fixtures fixed"
    elif env.spec.name.removesuffix("-d1") in D1_KEEPS_YAW:
        assert np.ptp(yaws) < 1e-9, f"d1 keeps the {fixture}'s yaw"
        assert np.ptp(places, axis=0).min() > 0.05, f"d1 moves the {fixture}"
    else:
        assert np.ptp(yaws) > np.radians(20), f"d1 turns the {fixture}"
    first = env.reset(5).object_poses
    again = env.reset_to(Scene.from_json(env.scene.to_json())).object_poses
    for name in first:
        assert first[name].isclose(again[name], atol_m=1e-9, atol_rad=1e-6)


# A kitchen demo is ~550 steps; CI records the d1 one (the same expert), the d0 one is slow.
EXPERT_TASKS = [
    *(t for t in SUITE_TASKS if t != "kitchen"),
    pytest.param("kitchen", marks=pytest.mark.slow),
]


@pytest.mark.parametrize("env", EXPERT_TASKS, indirect=True)
def test_expert_demo_succeeds_and_replays_exactly(env: TaskEnv) -> None:
    demo = record_expert_demo(env, 1, images=False)  # the checker looks at images
    assert demo.success
    assert len(demo) <= env.spec.step_budget
    replayed = replay_demo(env, demo)
    assert replayed.success
    np.testing.assert_array_equal(replayed.eef_poses, demo.eef_poses)
    for name in demo.object_names:
        np.testing.assert_array_equal(replayed.object_poses[name], demo.object_poses[name])


@pytest.mark.parametrize("task", list(FIXTURES))
def test_datasets_say_which_distribution(task: str) -> None:
    assert env_kwargs_for(task)["distribution"] == "d0"
    assert env_kwargs_for(f"{task}-d1")["distribution"] == "d1"
    assert task_spec(f"{task}-d1").object_names == task_spec(task).object_names


def test_scene_for_another_task_is_refused(coffee: TaskEnv) -> None:
    scene = Scene("stack", {n: Pose.identity() for n in task_spec("stack").object_names})
    with pytest.raises(SceneError, match="scene is for task 'stack'"):
        coffee.reset_to(scene)


# A pod down on the holder's floor: its centre in the holder's frame (the cup's centre).
FLOOR_TOP = 2 * HOLDER_FLOOR[0] + HOLDER_FLOOR[1] - HOLDER_HALF_HEIGHT
SEATED = Pose.from_position([0, 0, FLOOR_TOP + POD_HALF_HEIGHT])


def _place_pod(env: TaskEnv, in_holder: Pose, *, lid: float, settle: int = 10) -> Pose:
    """Reset ``env`` with the pod's centre at ``in_holder`` (holder frame) and the lid at
    ``lid`` [rad]; step ``settle`` times, the arm holding still. Returns the pod, holder frame."""
    obs = env.reset(0)
    pod = obs.object_poses["pod_holder"] @ in_holder @ Pose.from_position([0, 0, -POD_HALF_HEIGHT])
    env.reset_to(env.make_scene(obs.object_poses["coffee_machine"], pod))  # type: ignore[attr-defined]
    env.set_joint_position("lid_hinge", lid)  # type: ignore[attr-defined]
    env.sim.forward()  # type: ignore[attr-defined]
    hold = np.concatenate([obs.eef_pose.position, obs.eef_pose.as_quat(), [-1.0]])
    for _ in range(settle):
        obs = env.step(hold)
    return obs.object_poses["pod_holder"].inv() @ obs.object_poses["coffee_pod"]


def test_coffee_pod_seated_in_the_holder_under_the_shut_lid_succeeds(coffee: TaskEnv) -> None:
    pod = _place_pod(coffee, SEATED, lid=0.0)
    assert pod.isclose(SEATED, atol_m=1e-3, atol_rad=0.02), "a seated pod stays seated"
    assert coffee.success_report() == {"pod_in_holder": True, "lid_closed": True}
    assert coffee.is_success()
    for lid, closed in ((LID_CLOSED - 0.02, True), (LID_CLOSED + 0.02, False), (LID_OPEN, False)):
        _place_pod(coffee, SEATED, lid=lid, settle=0)
        report = coffee.success_report()
        assert report == {"pod_in_holder": True, "lid_closed": closed}, f"lid at {lid:.2f} rad"


def test_coffee_pod_on_the_holders_rim_or_off_its_axis_fails(coffee: TaskEnv) -> None:
    # 3 mm off centre (within MimicGen's horizontal bound), its bottom on the rim: it stays up
    on_rim = Pose.from_position([0.003, 0.0, HOLDER_HALF_HEIGHT + POD_HALF_HEIGHT + 0.001])
    pod = _place_pod(coffee, on_rim, lid=0.0)
    assert pod.position[2] > HOLDER_HALF_HEIGHT + 0.02, "the pod rests on the rim, not inside"
    assert coffee.success_report() == {"pod_in_holder": False, "lid_closed": True}
    # a state, not physics: seated, but further off the axis than the two radii differ
    off_axis = SEATED @ Pose.from_position([HOLDER_RADII[1] - POD_RADIUS + 0.001, 0.0, 0.0])
    _place_pod(coffee, off_axis, lid=0.0, settle=0)
    assert coffee.success_report() == {"pod_in_holder": False, "lid_closed": True}
    _place_pod(coffee, SEATED @ Pose.from_position([0.0, 0.0, 0.05]), lid=LID_OPEN, settle=0)
    assert coffee.success_report()["pod_in_holder"] is False, "a pod above the holder is out"


@pytest.fixture(scope="module")
def mug_cleanup() -> Iterator[TaskEnv]:
    env = make_env("mug-cleanup", render_on_reset=False)
    yield env
    env.close()


def test_mug_cleanup_scenes_are_mimicgens() -> None:
    from demoforge.envs.robosuite_tasks.mug_cleanup import MugCleanup, MugCleanupD1

    rng = np.random.default_rng(0)
    for task, cabinet_box, mug_box in (
        (MugCleanup, ((0.0, 0.0), (0.3, 0.3)), ((-0.15, 0.15), (-0.25, -0.1))),
        (MugCleanupD1, ((-0.15, 0.05), (0.25, 0.35)), ((-0.25, 0.15), (-0.3, -0.15))),
    ):
        env = task(render_on_reset=False)
        try:
            scenes = [env.sample_scene(rng, None).object_poses for _ in range(200)]
        finally:
            env.close()
        for name, box in (("cabinet", cabinet_box), ("mug", mug_box)):
            xy = np.array([s[name].position[:2] for s in scenes])
            assert np.all(xy >= np.array(box)[:, 0] - 1e-9) and np.all(
                xy <= np.array(box)[:, 1] + 1e-9
            )
        yaws = np.sort([s["mug"].rotation.as_euler("xyz")[2] for s in scenes])
        assert np.max(np.diff(yaws)) < np.radians(20) and np.ptp(yaws) > np.radians(340), "any yaw"


def _place_mug(env: TaskEnv, tilt_deg: float, *, drawer: float = 0.0, settle: int = 0) -> None:
    """Reset ``env`` (seed 0) with the mug's bottom on the middle of the drawer's bottom, tipped
    by ``tilt_deg`` about its x axis, the drawer out by ``drawer`` [m]; step ``settle`` times.
    The bottom sinks 0.2 mm into the drawer's, as a resting mug's does."""
    from demoforge.envs.robosuite_tasks.mug_cleanup import (
        MUG_BOTTOM,
        drawer_cavity,
        drawer_in_cabinet,
    )

    obs = env.reset(0)
    cabinet = obs.object_poses["cabinet"]
    tipped = Pose(np.zeros(3), Rotation.from_euler("x", tilt_deg, degrees=True))
    floor = drawer_cavity() @ Pose.from_position([0, 0, -0.0002])
    bottom = cabinet @ drawer_in_cabinet(drawer) @ floor @ tipped
    env.set_joint_position("drawer_slide", -drawer)  # type: ignore[attr-defined]
    env.set_free_pose("mug", bottom @ Pose.from_position([0, 0, -MUG_BOTTOM]))  # type: ignore[attr-defined]
    env.sim.forward()  # type: ignore[attr-defined]
    hold = np.concatenate([obs.eef_pose.position, obs.eef_pose.as_quat(), [-1.0]])
    for _ in range(settle):
        env.step(hold)


def test_an_upright_mug_in_the_closed_drawer_succeeds(mug_cleanup: TaskEnv) -> None:
    _place_mug(mug_cleanup, 0.0, settle=20)
    assert mug_cleanup.success_report() == {
        "mug_in_drawer": True,
        "mug_upright": True,
        "drawer_closed": True,
    }, "a mug set down upright stays upright, touching the drawer's bottom"
    # MimicGen's upright test, 1 - cos(tilt) < 1e-3, is a tilt under 2.56 degrees
    for tilt, upright in ((2.4, True), (2.7, False), (5.0, False)):
        _place_mug(mug_cleanup, tilt)
        report = mug_cleanup.success_report()
        assert report == {"mug_in_drawer": True, "mug_upright": upright, "drawer_closed": True}


def test_a_mug_in_the_open_drawer_or_off_its_bottom_fails(mug_cleanup: TaskEnv) -> None:
    from demoforge.envs.robosuite_tasks.mug_cleanup import DRAWER_TRAVEL

    for out, closed in ((DRAWER_TRAVEL, False), (0.015, False), (0.005, True)):
        _place_mug(mug_cleanup, 0.0, drawer=out)
        report = mug_cleanup.success_report()
        assert report == {"mug_in_drawer": True, "mug_upright": True, "drawer_closed": closed}
    obs = mug_cleanup.reset(0)
    lifted = obs.object_poses["mug"] @ Pose.from_position([0, 0, 0.002])
    mug_cleanup.set_free_pose("mug", lifted)  # type: ignore[attr-defined]
    mug_cleanup.sim.forward()  # type: ignore[attr-defined]
    assert mug_cleanup.success_report()["mug_in_drawer"] is False, "on the table"
    _place_mug(mug_cleanup, 0.0)
    raised = mug_cleanup.object_poses()["mug"] @ Pose.from_position([0, 0, 0.01])  # type: ignore[attr-defined]
    mug_cleanup.set_free_pose("mug", raised)  # type: ignore[attr-defined]
    mug_cleanup.sim.forward()  # type: ignore[attr-defined]
    assert mug_cleanup.success_report()["mug_in_drawer"] is False, "1 cm above the bottom"


@pytest.mark.slow
def test_mug_cleanup_expert_solves_95_percent_of_50_d1_seeds_within_the_budget() -> None:
    env = make_env("mug-cleanup-d1", render_on_reset=False)
    solved = 0
    try:
        for seed in range(50):
            demo = record_expert_demo(env, seed, images=False)
            # a demo cut off by the step budget ends where the expert was, not where it was done
            assert len(demo.actions) < env.spec.step_budget, f"seed {seed} ran out of steps"
            solved += bool(demo.success and replay_demo(env, demo).success)
    finally:
        env.close()
    assert solved >= 48, f"{solved} of 50 seeds solved and replayed"


@pytest.fixture(scope="module")
def kitchen() -> Iterator[TaskEnv]:
    env = make_env("kitchen", render_on_reset=False)
    yield env
    env.close()


def test_kitchen_story_turns_on_at_zero_and_cooks_only_with_the_stove_on() -> None:
    from demoforge.envs.robosuite_tasks.kitchen import SWITCH_RANGE, KitchenStory

    off = KitchenStory()
    assert off.advance(-0.01, True) == off, "an off stove cooks nothing"
    on = off.advance(0.0, False)
    assert on == KitchenStory(stove_on=True, cooked=False), "at 0 rad the stove is on"
    cooked = on.advance(SWITCH_RANGE, True)
    assert cooked == KitchenStory(stove_on=True, cooked=True)
    later = cooked.advance(-SWITCH_RANGE, False)
    assert later == KitchenStory(stove_on=False, cooked=True), "cooking is history: it stays"


def _hold(env: TaskEnv, steps: int) -> None:
    """Step with the gripper held where it is (open), far above everything."""
    eef = env.observe(render=False).eef_pose  # type: ignore[attr-defined]
    for _ in range(steps):
        env.step(np.concatenate([eef.as_pos_quat(), [-1.0]]))


def _bread_in(pot: Pose) -> Pose:
    """The bread lying flat on the floor of ``pot``, in the middle."""
    from demoforge.envs.robosuite_tasks.kitchen import BREAD_HALF, POT_FLOOR_HALF, POT_FLOOR_Z

    return pot @ Pose.from_position([0, 0, POT_FLOOR_Z + POT_FLOOR_HALF[2] + BREAD_HALF[2]])


def test_kitchen_success_needs_the_whole_story(kitchen: TaskEnv) -> None:
    from demoforge.envs.robosuite_tasks.kitchen import (
        POT_BOTTOM,
        SERVING_Z,
        SWITCH_RANGE,
        burner_top,
    )

    env = kitchen
    poses = dict(env.reset(0).object_poses)
    served = poses["serving_region"] @ Pose.from_position([0, 0, -SERVING_Z - POT_BOTTOM])
    on_stove = burner_top(poses["stove"]) @ Pose.from_position([0, 0, -POT_BOTTOM])
    env.reset_to(env.make_scene({**poses, "pot": on_stove, "bread": _bread_in(on_stove)}))  # type: ignore[attr-defined]
    _hold(env, 5)
    assert env.pot_on_burner() and env.bread_in_pot()  # type: ignore[attr-defined]
    assert env.success_report()["cooked"] is False, "the stove is still off"
    env.set_joint_position("switch_hinge", SWITCH_RANGE)  # type: ignore[attr-defined]
    _hold(env, 3)
    assert env.success_report() == {
        "cooked": True,
        "pot_served": False,
        "bread_in_pot": True,
        "stove_off": False,
    }
    env.set_free_pose("pot", served)  # type: ignore[attr-defined]
    env.set_free_pose("bread", _bread_in(served))  # type: ignore[attr-defined]
    _hold(env, 10)
    assert env.success_report()["pot_served"] and not env.is_success(), "the stove is still on"
    env.set_joint_position("switch_hinge", -SWITCH_RANGE)  # type: ignore[attr-defined]
    _hold(env, 3)
    assert env.is_success()
    # The same end state in a run whose stove was never on is no success.
    env.reset_to(env.make_scene({**poses, "pot": served, "bread": _bread_in(served)}))  # type: ignore[attr-defined]
    _hold(env, 10)
    assert env.success_report() == {
        "cooked": False,
        "pot_served": True,
        "bread_in_pot": True,
        "stove_off": True,
    }


def test_kitchen_serves_within_mimicgens_box_and_needs_the_bread_touching(
    kitchen: TaskEnv,
) -> None:
    from demoforge.envs.robosuite_tasks.kitchen import POT_BOTTOM, SERVED, SERVING_Z

    env = kitchen
    poses = env.reset(0).object_poses
    centre = poses["serving_region"] @ Pose.from_position([0, 0, -SERVING_Z - POT_BOTTOM])
    for axis, limit in enumerate(SERVED[:2]):
        for offset, inside in ((limit - 0.002, True), (limit + 0.002, False)):
            shift = np.zeros(3)
            shift[axis] = offset
            env.set_free_pose("pot", Pose.from_position(centre.position + shift))  # type: ignore[attr-defined]
            env.sim.forward()  # type: ignore[attr-defined]
            assert env.pot_served() is inside, (axis, offset)  # type: ignore[attr-defined]
    assert not env.bread_in_pot(), "the bread on the table, away from the pot"  # type: ignore[attr-defined]


def test_kitchen_scenes_are_mimicgens() -> None:
    from demoforge.envs.robosuite_tasks.kitchen import D0, D1, RADII, TABLE_SHIFT, KitchenD1

    env = KitchenD1(render_on_reset=False)
    try:
        rng = np.random.default_rng(0)
        d1 = [env.sample_scene(rng, None).object_poses for _ in range(200)]
    finally:
        env.close()
    for name, ((x0, x1), (y0, y1), (a0, a1)) in D1.items():
        xy = np.array([s[name].position[:2] for s in d1]) - [TABLE_SHIFT, 0]
        assert np.all((xy >= [x0, y0]) & (xy <= [x1, y1])), name
        yaws = np.array([s[name].rotation.as_euler("xyz")[2] for s in d1])
        low, high = np.angle(np.exp(1j * a0)), np.angle(np.exp(1j * a1))
        if a0 == a1:
            assert np.allclose(np.abs(yaws), abs(low)), f"d1 keeps the {name}'s yaw"
        else:
            assert low <= yaws.min() < low + 0.2 and high - 0.2 < yaws.max() <= high, name
    for s in d1:
        for i, a in enumerate(D1):
            for b in list(D1)[i + 1 :]:
                gap = np.linalg.norm(s[a].position[:2] - s[b].position[:2])
                assert gap > RADII[a] + RADII[b], (a, b)
    assert D0["stove"][0] == (0.23, 0.23) and D0["pot"][2] == (-0.1, 0.1)


@pytest.mark.slow
def test_kitchen_expert_solves_95_percent_of_50_d1_seeds() -> None:
    env = make_env("kitchen-d1", render_on_reset=False)
    try:
        successes = sum(record_expert_demo(env, seed, images=False).success for seed in range(50))
    finally:
        env.close()
    assert successes >= 48
