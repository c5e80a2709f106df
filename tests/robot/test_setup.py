from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from demoforge.core import Pose
from demoforge.robot import setup as hardware_setup
from demoforge.robot.errors import RobotConfigError
from demoforge.robot.setup import load_setup

assert hardware_setup.__doc__ is not None
EXAMPLE = hardware_setup.__doc__.split("Example::")[1].split("Camera poses")[0]


def test_the_documented_example_loads(tmp_path: Path) -> None:
    path = tmp_path / "hardware.yaml"
    path.write_text(EXAMPLE)
    setup = load_setup(path)
    assert setup.limits.max_step == 0.02 and setup.limits.workspace.high == (0.75, 0.35, 0.6)
    assert np.allclose(setup.home_pose().position, [0.45, 0.0, 0.35])
    assert [c.name for c in setup.cameras] == ["overview"] and setup.cameras[0].fps == 30
    perception = setup.perception
    assert perception is not None and perception.reference == tmp_path / "demo-rgbd"  # beside it
    assert perception.objects["green_block"] == "green cube"
    assert perception.fixed_poses()["goal_region"].isclose(Pose.from_position([0.5, 0.1, 0.02]))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("max_step: 0.02", "max_step: -1"), r"limits: .*SafetyLimits.max_step must be positive"),
        (("host: 172.16.0.2", "hots: 172.16.0.2"), r"hots: Extra inputs are not permitted"),
        (("host: 172.16.0.2", ""), r"setup: .*the franka driver needs host .* and cameras"),
        (
            ("      fixed:", "      masks: recorded\n      fixed:"),
            r"recorded stands in .* simulated driver only",
        ),
        (("driver: franka", "driver: simulated"), r"driver: simulated needs simulated:"),
        (("high: [0.75, 0.35, 0.6]", "high: [0.75, 0.35, 0.0]"), r"workspace low .* below high"),
        (("high: [0.75, 0.35, 0.6]", "high: [.inf, 0.35, 0.6]"), r"bounds must be finite"),
        (("high: [0.75, 0.35, 0.6]", "high: [9.0, 0.35, 0.6]"), r"more than the arm reaches"),
        (("max_step: 0.02", "max_step: 5"), r"max_step is 5, over the robot's own maximum 0.2"),
        (("max_step: 0.02", "max_step: .nan"), r"SafetyLimits.max_step must be positive"),
    ],
)
def test_a_bad_setup_is_one_error_naming_the_field(
    tmp_path: Path, change: tuple[str, str], message: str
) -> None:
    path = tmp_path / "hardware.yaml"
    path.write_text(EXAMPLE.replace(*change))
    with pytest.raises(RobotConfigError, match=message):
        load_setup(path)
    with pytest.raises(RobotConfigError, match="cannot read the hardware set-up"):
        load_setup(tmp_path / "missing.yaml")
