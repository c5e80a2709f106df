"""The robot layer: run the engine on hardware, with hard safety limits (paper §III-F).

- :class:`~demoforge.robot.protocol.Robot`: what a hardware driver provides (move the
  end effector to a goal, the gripper, the EE pose, the cameras, stop).
- :class:`~demoforge.robot.limits.SafetyLimits` and
  :class:`~demoforge.robot.limits.GuardedRobot`: every command is checked against the
  workspace box and the speed and step limits *before* it reaches the driver.
- :class:`~demoforge.robot.hardware_env.HardwareTaskEnv`: a ``TaskEnv`` over a robot, a
  human operator (:mod:`~demoforge.robot.operator`) and an object-pose source
  (:mod:`~demoforge.robot.object_poses`), so ``generate`` runs on hardware.
- Drivers, imported only when asked: :mod:`~demoforge.robot.franky` (Franka Panda through
  franky-control) and :mod:`~demoforge.robot.realsense` (RealSense RGB-D cameras).
- :mod:`~demoforge.robot.setup`: the hardware set-up file (YAML) and ``connect``;
  :mod:`~demoforge.robot.session` opens one as the env ``generate --robot`` rolls out on.
- :class:`~demoforge.robot.simulated.SimulatedRobot`: a kinematic STAND-IN for tests.

Importing this package loads no driver.
"""
