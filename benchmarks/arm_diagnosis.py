"""Why a Panda plan fails on another arm: what each rollout did at each key pose.

    python benchmarks/arm_diagnosis.py --task coffee --arm Kinova3 --scenes 4

benchmarks/arms.py calls :func:`diagnose` for its table's "why" section. The plan source is
the one of benchmarks/arm_gains.py: the heuristic annotation of the scripted Panda demo of
seed 0, placed in each scene (seeds 1000..) by the geometric rules, run open loop until the
task is solved or the plan ends. Per rollout and key pose it records:

- ``closest_mm``: how near the tool frame came to the key pose's goal position, over the
  steps from the key pose's timestep to the next one's. An arm that never gets within a
  few millimetres of a key pose cannot hold that pose (out of reach, or a singular arm).
- ``sigma_min``: at that closest step, the smallest singular value of the grip site's
  translational Jacobian over the arm's joints [m/rad]. Near zero, the arm is at a
  singularity (the elbow stretched out): OSC_POSE then swings the elbow and the tool with it.
- ``joint_margin``, ``limit_joint``: at that step, the smallest distance of a limited joint
  from its limit [rad], and which joint (counted from the base, 1-based).
- ``early_contact``: for a key pose that closes the gripper on an object, whether the
  fingers touched that object in the steps before the close command: the open fingers
  landed on it instead of around it.
- ``slip_mm``, ``slip_deg``: for the same grasps, how far the object moved in the grip,
  from ``SETTLE_STEPS`` after the close command to the last step before the gripper opens
  again (the object's pose in the tool frame, then and there): a loose grasp lets a
  carried object turn or hang.

and, per rollout, the success criteria left unmet.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import mujoco
import numpy as np
from arm_gains import plan_source

from demoforge.core import Pose
from demoforge.envs import make_env
from demoforge.retarget.geometric import GeometricRetargeter
from demoforge.retarget.plan import plan_scene

FIRST_SCENE = 1000  # apart from generation's scenes, as arm_gains.py
APPROACH_STEPS = 10  # steps before a close command in which finger contact counts as early
SETTLE_STEPS = 10  # steps after a close command before the grip is taken as made


def _gripper_touches(sim: Any, body: str) -> bool:
    """Whether a geom of ``body`` touches a geom of the gripper."""
    model, data = sim.model, sim.data
    try:
        target = model.body_name2id(body)
    except ValueError:
        return False
    for contact in data.contact[: data.ncon]:
        bodies = (model.geom_bodyid[contact.geom1], model.geom_bodyid[contact.geom2])
        if target in bodies:
            other = bodies[1] if bodies[0] == target else bodies[0]
            if model.body_id2name(other).startswith("gripper0"):
                return True
    return False


def _arm_state(env: Any) -> tuple[float, float, str | None]:
    """The grip site's smallest Jacobian singular value, and the joint nearest its limit."""
    robot, sim = env._robot, env.sim
    model, data = sim.model._model, sim.data._data
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, int(robot.eef_site_id["right"]))
    sigma = float(np.linalg.svd(jacp[:, robot._ref_joint_vel_indexes], compute_uv=False).min())
    joints = np.asarray(robot.joint_indexes)
    low, high = model.jnt_range[joints].T
    limited = model.jnt_limited[joints].astype(bool) & (high > low)
    q = data.qpos[robot._ref_joint_pos_indexes]
    margins = np.where(limited, np.minimum(q - low, high - q), np.inf)
    nearest = int(np.argmin(margins))
    if not np.isfinite(margins[nearest]):
        return sigma, float("inf"), None
    return sigma, float(margins[nearest]), f"joint {nearest + 1}"


def rollout(env: Any, seed: int) -> dict[str, Any]:
    """One scene: the plan run open loop, measured at every key pose."""
    source, annotation = plan_source(env.spec.name)
    first = env.reset(seed)
    plan = plan_scene(annotation, source, first, GeometricRetargeter(), env.spec.workspace)
    steps = len(plan.actions)
    ends = [*plan.timesteps[1:], steps]
    key = [{"closest_mm": float("inf"), "sigma_min": None, "joint_margin": None,
            "limit_joint": None, "early_contact": None, "slip_mm": None, "slip_deg": None}
           for _ in plan.timesteps]  # fmt: skip
    grip = plan.actions[:, 7] > 0
    commands = np.flatnonzero(grip[1:] & ~grip[:-1]) + 1  # steps where a close command starts
    closes = {}  # key index -> the step of its close command, for keys that grasp an object
    for k, pose in enumerate(annotation.key_poses):
        before = annotation.key_poses[k - 1].gripper if k else -1.0
        if pose.gripper > 0 > before and pose.rule.object:
            mine = commands[(commands > plan.timesteps[k - 1]) & (commands < ends[k])]
            if len(mine):
                closes[k] = int(mine[0])
    opens = np.flatnonzero(~grip[1:] & grip[:-1]) + 1  # steps where an open command starts
    held: dict[int, Pose] = {}  # grasp key -> the object's pose in the tool frame, once settled
    solved = False
    for t, action in enumerate(plan.actions):
        obs = env.step(action)
        for k, (start, end) in enumerate(zip(plan.timesteps, ends, strict=True)):
            if start <= t < end:
                gap = 1000 * float(np.linalg.norm(obs.eef_pose.position - plan.key_goals[k, :3]))
                if gap < key[k]["closest_mm"]:
                    sigma, margin, joint = _arm_state(env)
                    key[k].update(closest_mm=gap, sigma_min=sigma, joint_margin=margin,
                                  limit_joint=joint)  # fmt: skip
        for k, command in closes.items():
            name = annotation.key_poses[k].rule.object
            if command - APPROACH_STEPS <= t < command and not key[k]["early_contact"]:
                key[k]["early_contact"] = _gripper_touches(env.sim, name)
            release = next((int(o) for o in opens if o > command), steps)
            if name in obs.object_poses and command + SETTLE_STEPS <= t < release:
                in_grip = obs.eef_pose.inv() @ obs.object_poses[name]
                settled = held.setdefault(k, in_grip)
                moved = settled.inv() @ in_grip
                key[k].update(slip_mm=1000 * float(np.linalg.norm(moved.position)),
                              slip_deg=float(np.degrees(moved.rotation.magnitude())))  # fmt: skip
        if env.is_success():
            solved = True
            break
    report = env.success_report()
    return {
        "seed": seed,
        "success": solved,
        "unmet": [name for name, met in report.items() if not met] if not solved else [],
        "steps": t + 1,
        "keys": key,
    }


def diagnose(task: str, arm: str, scenes: int) -> dict[str, Any]:
    """``scenes`` rollouts of the Panda plan source on ``arm``, with the key poses' labels."""
    _, annotation = plan_source(task)
    env = make_env(task, arm=arm, render_on_reset=False)
    try:
        rollouts = [rollout(env, seed) for seed in range(FIRST_SCENE, FIRST_SCENE + scenes)]
    finally:
        env.close()
    labels = [f"{k}: {p.rule.kind.value} {p.rule.object or ''}".strip()
              for k, p in enumerate(annotation.key_poses)]  # fmt: skip
    return {"task": task, "arm": arm, "key_poses": labels, "rollouts": rollouts}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="coffee")
    parser.add_argument("--arm", default="Kinova3")
    parser.add_argument("--scenes", type=int, default=4)
    args = parser.parse_args()
    print(json.dumps(diagnose(args.task, args.arm, args.scenes), indent=1))


if __name__ == "__main__":
    main()
