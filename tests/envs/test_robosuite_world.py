"""What the robosuite tasks share with MimicGen's set-up: table, control rate, start pose.

Real MuJoCo resets; skipped without the ``robosuite`` extra.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("robosuite")

from demoforge.envs import make_env  # noqa: E402
from demoforge.envs.robosuite_tasks.world import START_NOISE, TABLE_SIZE  # noqa: E402


def test_the_arm_starts_near_home_by_its_scenes_seed_and_at_home_without_one() -> None:
    env = make_env("coffee", render_on_reset=False)
    try:
        arm = env._robot  # type: ignore[attr-defined]
        joints = arm._ref_joint_pos_indexes
        home = np.array(env._home_joints)  # type: ignore[attr-defined]
        starts = []
        for seed in range(8):
            env.reset(seed)
            starts.append(env.sim.data.qpos[joints].copy())  # type: ignore[attr-defined]
        offsets = np.array(starts) - home
        assert 0.5 * START_NOISE < offsets.std() < 2 * START_NOISE
        assert not np.allclose(starts[0], starts[1])
        env.reset(3)
        again = env.sim.data.qpos[joints].copy()  # type: ignore[attr-defined]
        np.testing.assert_array_equal(again, starts[3])
        # the controller holds its nullspace at the start pose, as robosuite's noisy reset does
        np.testing.assert_array_equal(arm.part_controllers["right"].initial_joint, starts[3])
        unseeded = dataclasses.replace(env.scene, seed=None)
        env.reset_to(unseeded)
        np.testing.assert_allclose(env.sim.data.qpos[joints], home, atol=1e-12)  # type: ignore[attr-defined]
        np.testing.assert_allclose(arm.part_controllers["right"].initial_joint, home, atol=1e-12)
    finally:
        env.close()


def test_mimicgens_table_and_control_rate() -> None:
    env = make_env("coffee", render_on_reset=False)
    try:
        assert TABLE_SIZE == (0.8, 0.8, 0.05)
        assert env._env.control_freq == 20  # type: ignore[attr-defined]
        before = env.reset(0)
        env.step(np.concatenate([before.eef_pose.as_pos_quat(), [-1.0]]))
        assert env.sim.data.time == pytest.approx(env.spec.control_period)  # type: ignore[attr-defined]
    finally:
        env.close()


def test_a_demo_read_back_from_its_file_replays_to_the_bit(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The file holds the run: the scene's rotated machine and the actions come back exactly.

    Seed 2358466747 draws a machine yaw whose quaternion changed in its last bit when read back
    before scenes were kept storable, and the replay then missed the holder.
    """
    from demoforge.data import read_demo, write_demos
    from demoforge.data.sources import record_expert_demo, replay_demo

    env = make_env("coffee-d1", render_on_reset=False)
    try:
        recorded = record_expert_demo(env, 2358466747, images=False)
        path = tmp_path / "demo.hdf5"
        write_demos(path, [recorded], {}, np.random.default_rng(0))
        replayed = replay_demo(env, read_demo(path, 0))
    finally:
        env.close()
    assert replayed.success == recorded.success
    np.testing.assert_array_equal(replayed.eef_poses, recorded.eef_poses)
    for name in recorded.object_names:
        np.testing.assert_array_equal(replayed.object_poses[name], recorded.object_poses[name])
