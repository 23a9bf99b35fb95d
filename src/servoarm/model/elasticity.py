"""Linear elasticity of a robot at a pose: natural frequencies and mode shapes, joint and TCP
deflections under a wrench and under gravity, and the Cartesian stiffness.

    from servoarm.model.elasticity import deflection, modes
    m = modes(robot, q)                                       # motors locked: M(q) against K
    d = deflection(robot, q, [0, 0, -1000, 0, 0, 0])          # N, Nm at the TCP, world frame

The joint stiffness K comes from the drives' ``elasticity`` blocks of the robot file (a joint
without one is rigid). Everything is linearised at q: the deflections are first order
(``K^-1 J^T w``), the modes those of M(q) and K alone (gravity's own stiffness dg/dq, about 5 %
of K on the KUKA KR300's soft wrist and far less elsewhere, is left out), and neither knows the
backlash.

Units: rad, m, N, Nm, Nm/rad, Hz. Joint angles are DH angles. A wrench is [force (3) N;
moment about the TCP (3) Nm]; a TCP deflection [translation (3) m; small rotation (3) rad]; both
in the world frame unless a name says tool.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import scipy.linalg

from ..io.errors import ServoarmError

MOTORS = ("locked", "free")
FRAMES = ("tool", "world")
SINGULAR_RATIO = 1e-6  # the scaled Jacobian's smallest over largest singular value: singular below


@dataclass(frozen=True)
class Modes:
    """Undamped natural frequencies and mode shapes of the linearised elastic robot at q.

    Attributes
    ----------
    q : (6,) array
        The joint angles [rad].
    motors : str
        ``locked`` (the motor shafts held: M(q) against K; each shape is the 6 link angles) or
        ``free`` (the rotors G^2 J_m as second masses; each shape is the 6 link angles, then the
        6 motor angles over the gear ratio).
    frequencies_hz : (k,) array
        Ascending [Hz]; one per elastic joint.
    mode_shapes : (k, 6) or (k, 12) array
        One shape per frequency, scaled to a largest entry of +1. A rigid joint is 0 in every
        shape with locked motors; with free motors its motor moves with its link.
    rigid_joints : tuple of int
        The joints without elasticity (0-based), which have no mode of their own.
    rigid_body_modes : int
        Zero frequencies left out: with free motors the unpowered robot can move without
        deforming (6); with locked motors none.
    """

    q: np.ndarray
    motors: str
    frequencies_hz: np.ndarray
    mode_shapes: np.ndarray
    rigid_joints: tuple[int, ...]
    rigid_body_modes: int

    def to_dict(self) -> dict:
        """The result as ``servoarm modes --json`` prints it."""
        return {
            "q": self.q.tolist(),
            "motors": self.motors,
            "frequencies_hz": self.frequencies_hz.tolist(),
            "mode_shapes": self.mode_shapes.tolist(),
            "rigid_joints": [j + 1 for j in self.rigid_joints],
            "rigid_body_modes": self.rigid_body_modes,
        }


def _elasticity(robot):
    dyn = robot.require_dynamics()
    e = dyn.elasticity
    if not e.any_elastic:
        raise ServoarmError(
            f"robot {robot.name} ({robot.source}) has no elastic joint: give a drive an "
            "'elasticity' block (stiffness, Nm/rad)"
        )
    return dyn, e


def _scaled(shapes: np.ndarray) -> np.ndarray:
    """Mode shapes (rows) scaled to a largest entry of +1."""
    return shapes / shapes[np.arange(len(shapes)), np.argmax(np.abs(shapes), axis=1)][:, None]


def modes(robot, q, motors: str = "locked") -> Modes:
    """Natural frequencies and mode shapes of the robot at q, undamped and linearised.

    Parameters
    ----------
    robot : servoarm.model.robot.Robot
        A robot with dynamics and at least one elastic joint.
    q : (6,) array
        DH joint angles [rad].
    motors : {"locked", "free"}
        ``locked``: det(K - w^2 M(q)) = 0 over the elastic joints (rigid ones held too).
        ``free``: the motors are second masses B = G^2 J_m (joint side) on the other end of each
        joint spring, and a rigid joint carries its rotor as armature.

    Returns
    -------
    Modes
    """
    if motors not in MOTORS:
        raise ServoarmError(f"motors {motors!r}: allowed are {', '.join(MOTORS)}")
    q = robot.checked_joints(q, "q", single=True)
    dyn, e = _elasticity(robot)
    mass = dyn.mass_matrix(q)
    elastic = np.flatnonzero(e.elastic)
    rigid = tuple(int(j) for j in np.flatnonzero(~e.elastic))
    c = e.stiffness[elastic]
    if motors == "locked":
        inertia, stiffness = mass[np.ix_(elastic, elastic)], np.diag(c)
    else:
        rotor = dyn.drive.gear_ratio**2 * dyn.drive.rotor_inertia
        n = 6 + len(elastic)
        inertia = np.zeros((n, n))
        inertia[:6, :6] = mass + np.diag(np.where(e.elastic, 0.0, rotor))
        inertia[6:, 6:] = np.diag(rotor[elastic])
        stiffness = np.zeros((n, n))
        for k, (j, cj) in enumerate(zip(elastic, c)):
            stiffness[np.ix_([j, 6 + k], [j, 6 + k])] = cj * np.array([[1.0, -1.0], [-1.0, 1.0]])
    masses = np.linalg.eigvalsh(inertia)
    if masses.min() <= 1e-9 * masses.max():
        raise ServoarmError(
            f"robot {robot.name}: the mass matrix at q = {np.round(q, 6).tolist()} rad is singular "
            f"(with {motors} motors), so it has no natural frequencies: a joint has no inertia "
            "about its axis (a point-mass payload on the last axis, for example)"
        )
    eigenvalues, vectors = scipy.linalg.eigh(stiffness, inertia)
    rigid_body = 0 if motors == "locked" else 6
    eigenvalues, vectors = eigenvalues[rigid_body:], vectors[:, rigid_body:]
    shapes = np.zeros((len(eigenvalues), 6 if motors == "locked" else 12))
    if motors == "locked":
        shapes[:, elastic] = vectors.T
    else:
        shapes[:, :6] = vectors[:6].T
        shapes[:, 6:] = vectors[:6].T  # a rigid joint's motor turns with its link
        shapes[:, 6 + elastic] = vectors[6:].T
    return Modes(q, motors, np.sqrt(np.maximum(eigenvalues, 0.0)) / (2 * np.pi), _scaled(shapes), rigid, rigid_body)


def lowest_frequency_map(robot, q, axes=(1, 2), grid=25, motors: str = "locked"):
    """The lowest natural frequency over a grid of two joints, the others held at q.

    Parameters
    ----------
    robot : servoarm.model.robot.Robot
        A robot with dynamics and an elastic joint.
    q : (6,) array
        DH joint angles [rad] of the joints not varied.
    axes : pair of int
        The two joints varied (0-based; default joints 2 and 3), each over its whole range.
    grid : int
        Points per joint (2 to 200).
    motors : {"locked", "free"}
        As in :func:`modes`.

    Returns
    -------
    first, second : (grid,) arrays
        The joint angles [rad] of the grid.
    frequency : (grid, grid) array
        The lowest frequency [Hz], ``frequency[i, k]`` at ``first[i]``, ``second[k]``.
    """
    q = robot.checked_joints(q, "q", single=True)
    if len(axes) != 2 or len(set(axes)) != 2 or not all(0 <= a < 6 for a in axes):
        raise ServoarmError(f"axes {axes!r}: two different joints, 0 to 5, are needed")
    if not 2 <= grid <= 200:
        raise ServoarmError(f"grid {grid!r}: 2 to 200 points per joint are allowed")
    a, b = axes
    first = np.linspace(robot.lower[a], robot.upper[a], grid)
    second = np.linspace(robot.lower[b], robot.upper[b], grid)
    frequency = np.empty((grid, grid))
    point = q.copy()
    for i, x in enumerate(first):
        for k, y in enumerate(second):
            point[a], point[b] = x, y
            frequency[i, k] = modes(robot, point, motors).frequencies_hz[0]
    return first, second, frequency


@dataclass(frozen=True)
class Deflection:
    """The deflection of the elastic robot at q under a wrench at the TCP and under gravity.

    Attributes
    ----------
    q : (6,) array
        The joint angles [rad].
    wrench : (6,) array
        The wrench acting on the robot at the TCP, world frame [N, Nm].
    joint_deflection : (6,) array
        Link less motor angle, ``K^-1 J^T w`` [rad]; 0 on rigid joints.
    tcp_deflection : (6,) array
        ``J`` times the joint deflection: translation [m] and small rotation [rad], world frame.
    cartesian_stiffness : (6, 6) array or None
        ``(J K^-1 J^T)^-1`` [N/m, N/rad, Nm/m, Nm/rad blocks], world frame at the TCP; None where
        the Jacobian is singular or a joint is rigid (then some direction is infinitely stiff),
        and ``stiffness_note`` says which.
    stiffness_note : str
        Empty, or why there is no Cartesian stiffness.
    gravity_joint_deflection, gravity_tcp_deflection : (6,) arrays
        The same for the load of gravity on the links and the payload (balancer included):
        ``-K^-1 tau_hold`` [rad] and J times it [m, rad].
    """

    q: np.ndarray
    wrench: np.ndarray
    joint_deflection: np.ndarray
    tcp_deflection: np.ndarray
    cartesian_stiffness: Optional[np.ndarray]
    stiffness_note: str
    gravity_joint_deflection: np.ndarray
    gravity_tcp_deflection: np.ndarray

    def to_dict(self) -> dict:
        """The result as ``servoarm deflection --json`` prints it."""
        k = self.cartesian_stiffness
        return {
            "q": self.q.tolist(),
            "wrench_world": self.wrench.tolist(),
            "joint_deflection": self.joint_deflection.tolist(),
            "tcp_deflection": self.tcp_deflection.tolist(),
            "cartesian_stiffness": None if k is None else k.tolist(),
            "stiffness_note": self.stiffness_note,
            "gravity_joint_deflection": self.gravity_joint_deflection.tolist(),
            "gravity_tcp_deflection": self.gravity_tcp_deflection.tolist(),
        }


def _singular_note(robot, jacobian: np.ndarray) -> str:
    # Rows of m against rows of rad: scale the translations by the arm's length to compare them.
    length = max(float(np.sum(np.hypot(robot.dh[:, 0], robot.dh[:, 1]))), 1e-3)
    s = np.linalg.svd(np.vstack([jacobian[:3] / length, jacobian[3:]]), compute_uv=False)
    if s[-1] < SINGULAR_RATIO * s[0]:
        return (
            f"the Jacobian is singular here (smallest singular value {s[-1]:.3g} of {s[0]:.3g}, lengths over "
            f"{length:.3g} m): the TCP is infinitely stiff in some direction, no Cartesian stiffness"
        )
    return ""


def tool_to_world(robot, q, wrench) -> np.ndarray:
    """A wrench [force N; moment Nm] given in the tool frame, turned into the world frame (the
    moment stays about the TCP)."""
    r = robot.fk(q).rotation
    w = np.asarray(wrench, float)
    return np.concatenate([r @ w[:3], r @ w[3:]])


def deflection(robot, q, wrench, frame: str = "world") -> Deflection:
    """Joint and TCP deflections of the elastic robot at q under a wrench at the TCP, its
    Cartesian stiffness, and the deflection under gravity alone.

    Parameters
    ----------
    robot : servoarm.model.robot.Robot
        A robot with dynamics and at least one elastic joint.
    q : (6,) array
        DH joint angles [rad].
    wrench : (6,) array
        Force [N] and moment about the TCP [Nm] that act on the robot at the TCP.
    frame : {"world", "tool"}
        The frame the wrench is given in.

    Returns
    -------
    Deflection
    """
    if frame not in FRAMES:
        raise ServoarmError(f"frame {frame!r}: allowed are {', '.join(FRAMES)}")
    q = robot.checked_joints(q, "q", single=True)
    w = np.asarray(wrench, float)
    if w.shape != (6,) or not np.all(np.isfinite(w)):
        raise ServoarmError(f"wrench: {np.asarray(wrench).tolist()} must be 6 finite numbers (N, N, N, Nm, Nm, Nm)")
    dyn, e = _elasticity(robot)
    w = tool_to_world(robot, q, w) if frame == "tool" else w
    jacobian = robot.jacobian(q)
    compliance = 1.0 / e.stiffness  # 0 on rigid joints
    joint = compliance * (jacobian.T @ w)
    gravity = -compliance * dyn.holding_torque(q)
    note = _singular_note(robot, jacobian)
    if not note and not e.elastic.all():
        note = (
            f"joints {', '.join(str(j + 1) for j in np.flatnonzero(~e.elastic))} are rigid: the TCP is "
            "infinitely stiff in some direction, no Cartesian stiffness"
        )
    stiffness = None
    if not note:
        inverse = np.linalg.inv(jacobian)
        stiffness = inverse.T @ np.diag(e.stiffness) @ inverse
        stiffness = 0.5 * (stiffness + stiffness.T)
    return Deflection(q, w, joint, jacobian @ joint, stiffness, note, gravity, jacobian @ gravity)


def without_elasticity(robot, keep=()):
    """A copy of the robot whose joints are rigid, except those in `keep` (0-based), which keep
    their elasticity block (a rigid joint's position loop reads the motor encoder).

    Parameters
    ----------
    robot : servoarm.model.robot.Robot
        A robot with dynamics.
    keep : iterable of int
        Joints that stay elastic.

    Returns
    -------
    servoarm.model.robot.Robot
        The rigid (or partly rigid) twin, loaded from the same file's values.
    """
    from .robot import Robot
    from .robotfile import RobotSpec

    robot.require_dynamics()
    data = robot.spec.model_dump(exclude_none=True)
    for j, drive in enumerate(data["dynamics"]["drives"]):
        if j not in set(keep):
            drive.pop("elasticity", None)
            drive["feedback"] = "motor"
    twin = Robot(RobotSpec.model_validate(data), f"{robot.source} (rigid joints)")
    if robot.dynamics.payload is not None:  # a payload mounted since loading stays on
        twin = twin.with_payload(robot.dynamics.payload)
    return twin
