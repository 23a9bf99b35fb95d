"""URDF export of a robot (kinematics, limits, inertias), and import of inertial data from a URDF.

The URDF's link_i is the frame that joint i turns (DH frame i-1 turned by theta_i about its z),
so joint i has the fixed part of DH row i-1 as its origin and z as its axis; the flange (DH
frame 6), the TCP and a payload are fixed links. URDF joint angles are then the DH angles.
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr  # user text in the file is escaped

import numpy as np

from .dynamics import BodyInertia
from ..io.errors import ServoarmError
from ..io.files import write_text_atomically
from ..kinematics.poses import angles_from_rotation
from .robot import Robot


def _num(v) -> str:
    """A float written with every digit (17 significant), so nothing is lost in the file."""
    return repr(float(v))


def _origin(t: np.ndarray) -> str:
    xyz = " ".join(_num(v) for v in t[:3, 3])
    rpy = " ".join(_num(v) for v in angles_from_rotation(t[:3, :3], "paper"))  # R = Rz(y) Ry(p) Rx(r)
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _inertial(body: BodyInertia, placement: np.ndarray) -> str:
    """<inertial> of a body given in a frame that sits at `placement` in the URDF link."""
    t = placement.copy()
    t[:3, 3] = placement[:3, :3] @ body.com + placement[:3, 3]
    i = body.inertia
    return (
        f'<inertial>{_origin(t)}<mass value="{_num(body.mass)}"/>'
        f'<inertia ixx="{_num(i[0, 0])}" ixy="{_num(i[0, 1])}" ixz="{_num(i[0, 2])}" iyy="{_num(i[1, 1])}" '
        f'iyz="{_num(i[1, 2])}" izz="{_num(i[2, 2])}"/></inertial>'
    )


def _breaks_triangle_inequality(body: BodyInertia) -> bool:
    moments = np.linalg.eigvalsh(body.inertia)
    return bool(np.any(2 * moments > moments.sum() * (1 + 1e-9)))


def urdf_text(robot: Robot) -> str:
    """The robot as URDF text: DH joint angles, SI units; inertias if the robot has dynamics.

    MuJoCo loads only physically consistent inertias (each principal moment at most the sum of
    the other two) and moving links with mass; the file says so in a comment where it matters."""
    dyn = robot.dynamics
    fixed = [robot.chain.link(i, 0.0) for i in range(6)]  # DH row i at theta = 0
    lines = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr(robot.name)}>",
        f"  <!-- {escape(robot.description)}; written by servoarm from {escape(robot.source)} -->",
        '  <link name="base_link"/>',
    ]
    if dyn is None:
        lines.insert(3, "  <!-- no inertial data: simulators such as MuJoCo need masses for the moving links -->")
    else:
        odd = [i + 1 for i, body in enumerate(dyn.links) if _breaks_triangle_inequality(body)]
        if odd:
            lines.insert(
                3,
                f"  <!-- the inertias of links {odd} break the triangle inequality: MuJoCo refuses them "
                "unless its compiler balances them (balanceinertia) -->",
            )
    for i in range(6):
        inertial = _inertial(dyn.links[i], fixed[i]) if dyn else ""
        lines.append(f'  <link name="link_{i + 1}">{inertial}</link>')
        effort = dyn.drive.max_torque[i] * abs(dyn.drive.gear_ratio[i]) if dyn else 0.0
        parent = "base_link" if i == 0 else f"link_{i}"
        lines.append(
            f'  <joint name="joint_{i + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link_{i + 1}"/>{_origin(robot.base if i == 0 else fixed[i - 1])}'
            f'<axis xyz="0 0 1"/><limit lower="{_num(robot.lower[i])}" upper="{_num(robot.upper[i])}" '
            f'velocity="{_num(robot.velocity[i])}" effort="{_num(effort)}"/></joint>'
        )
    lines.append('  <link name="flange"/>')
    lines.append(
        f'  <joint name="flange_joint" type="fixed"><parent link="link_6"/><child link="flange"/>'
        f"{_origin(fixed[5])}</joint>"
    )
    lines.append('  <link name="tcp"/>')
    lines.append(
        f'  <joint name="tcp_joint" type="fixed"><parent link="flange"/><child link="tcp"/>'
        f"{_origin(robot.tool)}</joint>"
    )
    if dyn and dyn.payload is not None and dyn.payload.mass > 0:
        lines.append(f'  <link name="payload">{_inertial(dyn.payload, np.eye(4))}</link>')
        lines.append(
            '  <joint name="payload_joint" type="fixed"><parent link="flange"/><child link="payload"/>'
            '<origin xyz="0 0 0" rpy="0 0 0"/></joint>'
        )
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def export_urdf(robot: Robot, path) -> None:
    write_text_atomically(Path(path), urdf_text(robot))


def link_bodies_from_urdf(robot: Robot, path, angles: str = "dh") -> list[BodyInertia]:
    """Inertial data of a URDF of this robot, as the six link bodies in DH frames 1..6.

    The URDF must have six revolute joints in a chain that move like the robot's DH joints;
    `angles` says whether its joint angles are DH angles ("dh", as servoarm writes them) or the
    controller's ("controller", as ROS-Industrial URDFs are). Everything fixed to a link (a
    flange, a tool) counts to that link. Checked at two joint vectors, to 1e-6 m or rad.
    """
    import pinocchio as pin

    if angles not in ("dh", "controller"):
        raise ServoarmError(f"angles {angles!r} is unknown; allowed: dh, controller")
    if not Path(path).is_file():
        raise ServoarmError(f"{path}: no such URDF file")
    try:
        with _quiet_stderr():  # urdfdom prints its complaints; the error below says what matters
            model = pin.buildModelFromUrdf(str(path))
    except (ValueError, RuntimeError, OSError) as exc:
        raise ServoarmError(f"{path}: cannot read URDF ({exc})") from None
    revolute = [
        j
        for j in model.joints[1:]
        if j.shortname() in ("JointModelRZ", "JointModelRevoluteUnaligned", "JointModelRX", "JointModelRY")
    ]
    if model.njoints != 7 or len(revolute) != 6:
        raise ServoarmError(
            f"{path}: {model.njoints - 1} moving joints ({len(revolute)} revolute); "
            "a chain of 6 revolute joints is needed"
        )
    data = model.createData()
    transforms = []
    for q in (np.array([0.3, -0.4, 0.5, -0.6, 0.7, -0.8]), np.array([-1.1, 0.6, -0.2, 1.3, -0.9, 2.0])):
        q_urdf = q if angles == "dh" else robot.controller_from_dh(q)
        pin.forwardKinematics(model, data, q_urdf)
        frames = robot.frames(q)
        transforms.append([np.linalg.inv(frames[i + 1]) @ data.oMi[i + 1].homogeneous for i in range(6)])
    for i in range(6):
        if np.abs(transforms[0][i] - transforms[1][i]).max() > 1e-6:
            raise ServoarmError(
                f"{path}: URDF joint {i + 1} ({model.names[i + 1]}) does not move like DH joint {i + 1} "
                f"of {robot.name} with {angles} angles"
            )
    bodies = []
    for i in range(6):
        x = transforms[0][i]
        inertia = pin.SE3(x[:3, :3], x[:3, 3]).act(model.inertias[i + 1])
        if not inertia.mass > 0:
            raise ServoarmError(
                f"{path}: the links that joint {i + 1} ({model.names[i + 1]}) moves have no mass (no <inertial> data)"
            )
        bodies.append(BodyInertia(float(inertia.mass), np.array(inertia.lever), np.array(inertia.inertia)))
    return bodies


@contextlib.contextmanager
def _quiet_stderr():
    """Silence what C++ libraries write to file descriptor 2."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
