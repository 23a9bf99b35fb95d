import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from servoarm.model.robot import Robot, bundled_robot_files

BUNDLED = sorted(bundled_robot_files())


@pytest.fixture(scope="session")
def robots() -> dict[str, Robot]:
    return {name: Robot.load(name) for name in BUNDLED}


@pytest.fixture(scope="session")
def nj130(robots) -> Robot:
    return robots["comau-nj130"]


def wrap(angle):
    """Angle difference mapped to (-pi, pi]."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def pose_errors(t_a, t_b):
    """(position error [m], rotation angle [rad]) between stacks of 4x4 transforms."""
    from servoarm.kinematics.poses import rotation_angle

    return (
        np.linalg.norm(t_a[..., :3, 3] - t_b[..., :3, 3], axis=-1),
        rotation_angle(t_a[..., :3, :3], t_b[..., :3, :3]),
    )


def make_robot(kinematics: dict, lower=(-np.pi,) * 6, upper=(np.pi,) * 6, **extra) -> Robot:
    """A robot from a kinematics block (SI units) with the given DH position limits [rad]."""
    from servoarm.model.robotfile import RobotSpec

    joints = [
        {"name": f"J{i + 1}", "position_dh": [lower[i], upper[i]], "velocity": 1.0, "acceleration": 1.0}
        for i in range(6)
    ]
    spec = RobotSpec.model_validate(
        {"format": "servoarm-robot/1", "name": "test", "kinematics": kinematics, "joints": joints, **extra}
    )
    return Robot(spec, "<test>")


SCRIPT = str(Path(sys.executable).with_name("servoarm"))  # the installed console script


def servoarm_cli(*argv, env=None) -> subprocess.CompletedProcess:
    """Run the console script; a user error must never show a traceback."""
    proc = subprocess.run([SCRIPT, *map(str, argv)], capture_output=True, text=True, env=env)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc
