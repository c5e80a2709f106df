"""The arms the robosuite tasks run on, and the one place where their grippers differ.

robosuite's single-arm robots, each with its default gripper. demoforge speaks of one tool
frame on every arm, so that an annotation's key poses made on one arm mean the same grasp on
another: robosuite's grip site (between the finger pads; pointing down is the same rotation
on every gripper), moved along its own z axis until the finger pads sit as far beyond it as
they do beyond the Panda's. The distance is measured from each arm's compiled model, not
written down per arm.

Sawyer's model in robosuite 1.5.1 does not compile under MuJoCo 3.3 (its head meshes are too
thin for a solid inertia); :func:`mend_robot_models` gives them a shell's, as robosuite's own
later release does.

The finger opening the observations carry is the gap of the Panda's two finger joints, and
the distance between the pad centres on the other grippers (whose joints either swing or, on
Sawyer's, are offset from the fingers' closed gap).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Pose

ARMS = ("Panda", "Sawyer", "IIWA", "UR5e", "Kinova3", "Jaco")  # the first is the default
PANDA_PAD_DEPTH = -0.0036  # [m] Panda's pad centres along its grip site's z (a test measures it)
# OSC_POSE stiffness kp per arm. The Panda's: robosuite's default 150, as MimicGen's tasks run
# it; it generates at or above 300 on each of Table I's distributions (panda-stiffness.md).
# The others: the best of 300, 1000 and 2000 on coffee and mug-cleanup in
# benchmarks/results/arm-gains.md (Jaco: none worked, so it keeps the 300 it was tried at).
OSC_STIFFNESS = {"Panda": 150.0, "Sawyer": 2000.0, "IIWA": 2000.0, "UR5e": 1000.0,
                 "Kinova3": 1000.0, "Jaco": 300.0}  # fmt: skip
SLIDING = ("PandaGripper",)  # grippers whose opening is their two finger joints' gap


@dataclass(frozen=True)
class ArmTool:
    """One arm's tool frame and finger opening, read from its robosuite model.

    ``tool_offset`` [m]: how far the tool frame lies along the grip site's z axis.
    """

    robot: Any  # robosuite's robot
    sim: Any
    tool_offset: float

    @classmethod
    def of(cls, robot: Any, sim: Any) -> ArmTool:
        """Measure ``robot`` in its current (reset, open) state; the Panda is the reference."""
        if robot.name == "Panda":
            return cls(robot, sim, 0.0)
        return cls(robot, sim, _pad_depth(robot, sim) - PANDA_PAD_DEPTH)

    def _site(self) -> Pose:
        site, data = self.robot.eef_site_id["right"], self.sim.data
        return Pose(
            np.array(data.site_xpos[site]),
            Rotation.from_matrix(np.array(data.site_xmat[site]).reshape(3, 3)),
        )

    def tool_pose(self) -> Pose:
        """The tool frame now, world frame."""
        site = self._site()
        if not self.tool_offset:
            return site
        return Pose(
            site.position + site.rotation.apply([0.0, 0.0, self.tool_offset]), site.rotation
        )

    def site_goal(self, position: NDArray[np.float64], rotation: Rotation) -> NDArray[np.float64]:
        """Where the grip site must go for the tool frame to reach ``position``."""
        if not self.tool_offset:
            return position
        return np.asarray(position - rotation.apply([0.0, 0.0, self.tool_offset]))

    def opening(self) -> float:
        """Finger opening [m] (see the module's note)."""
        gripper = self.robot.gripper["right"]
        if type(gripper).__name__ in SLIDING:
            qpos = self.sim.data.qpos[self.robot._ref_gripper_joint_pos_indexes["right"]]
            return float(qpos[0] - qpos[1])
        left, right = _pad_centres(self.robot, self.sim)
        return float(np.linalg.norm(left - right))

    def opening_axis(self) -> NDArray[np.float64]:
        """The unit direction, in the tool frame, the fingers open along."""
        left, right = _pad_centres(self.robot, self.sim)
        axis = self.tool_pose().rotation.inv().apply(left - right)
        return np.asarray(axis / np.linalg.norm(axis))


def _pad_centres(robot: Any, sim: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The left and the right finger pads' centres, world frame."""
    geoms = robot.gripper["right"].important_geoms
    left, right = (
        np.mean(sim.data.geom_xpos[[sim.model.geom_name2id(n) for n in geoms[side]]], axis=0)
        for side in ("left_fingerpad", "right_fingerpad")
    )
    return np.asarray(left), np.asarray(right)


def _pad_depth(robot: Any, sim: Any) -> float:
    """The pad centres' mean position along the grip site's z axis [m]."""
    site = robot.eef_site_id["right"]
    frame = np.array(sim.data.site_xmat[site]).reshape(3, 3)
    centres = _pad_centres(robot, sim)
    return float(np.mean([frame[:, 2] @ (c - sim.data.site_xpos[site]) for c in centres]))


def mend_robot_models() -> None:
    """Register a Sawyer whose head meshes have shell inertia (robosuite PR #662), once."""
    from robosuite.models.robots.manipulators import sawyer_robot

    if getattr(sawyer_robot.Sawyer, "_mended", False):
        return

    class Sawyer(sawyer_robot.Sawyer):  # the same name: robosuite's registry now builds this one
        _mended = True

        def __init__(self, idn: int | str = 0) -> None:
            super().__init__(idn)
            for mesh in self.asset.iter("mesh"):
                if "head" in mesh.get("name", ""):
                    mesh.set("inertia", "shell")

    sawyer_robot.Sawyer = Sawyer
