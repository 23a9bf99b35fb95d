"""A robot: its DH chain, joint limits and controller joint mapping, with FK and IK.

Units: metres, radians, seconds. Joint angles are DH angles unless a name says
``controller``; q_controller = sign * q_dh + offset per joint.
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Optional

import numpy as np

from .. import _core
from .dynamics import Dynamics
from ..io.errors import ServoarmError, shown
from ..kinematics.poses import (
    ORTHONORMAL_TOLERANCE,
    Pose,
    as_plain_float64,
    check_rotation,
    real_array_or_none,
    rotation_from_angles,
    rotation_from_quaternion,
)
from ..io.plausible import check_angles, check_lengths
from .robotfile import FrameSpec, RobotSpec, read_robot_spec

# The flag names of the C++ status bits, most severe first (the first present is `status`).
_FLAGS = (
    (_core.BRANCH_UNREACHABLE, "branch_unreachable"),
    (_core.OUT_OF_LIMITS, "out_of_limits"),
    (_core.SHOULDER_SINGULAR, "shoulder_singular"),
    (_core.ELBOW_SINGULAR, "elbow_singular"),
    (_core.WRIST_SINGULAR, "wrist_singular"),
)
_REACH = ("reachable", "beyond_reach", "inside_reach", "inside_shoulder_offset")
_UNUSABLE = _core.BRANCH_UNREACHABLE | _core.OUT_OF_LIMITS
MAX_JOINT_ANGLE = 1e4  # [rad], 1600 turns: beyond it sines lose their digits
# Branch b of the C++ solver: ARM = +1 if b & 4, ELBOW = +1 if b & 2, FLIP = +1 if b & 1.
BRANCH_FLAGS = np.array([[1 if b & 4 else -1, 1 if b & 2 else -1, 1 if b & 1 else -1] for b in range(8)])
# The same as Python ints, and the flag names of every status byte: looked up, not built, per call.
_BRANCH_CONFIGURATION = [tuple(int(v) for v in row) for row in BRANCH_FLAGS]
_FLAG_NAMES = [tuple(name for bit, name in _FLAGS if status & bit) for status in range(256)]


def opw_to_dh(a1, a2, b, c1, c2, c3, c4) -> np.ndarray:
    """DH rows [a, d, alpha, theta_offset] whose DH angles equal opw_kinematics' internal angles.

    The axes point as in opw_kinematics (joints 2, 3 and 5 about +y, 1, 4 and 6 about +z of
    the parent), so q_dh = q_opw and the DH flange frame 6 is the OPW tool frame.
    """
    h = np.pi / 2
    return np.array(
        [
            [a1, c1, -h, 0.0],
            [c2, b, 0.0, -h],
            [a2, 0.0, h, h],
            [0.0, c3, -h, 0.0],
            [0.0, 0.0, h, 0.0],
            [0.0, c4, 0.0, 0.0],
        ]
    )


# The DH entries that define each closed-form class: (row, column, value or None for +-pi/2);
# columns 0 a, 1 d, 2 alpha.
_STRUCTURE = {
    "opw": [
        (0, 2, None),
        (1, 2, 0.0),
        (2, 2, None),
        (3, 2, None),
        (4, 2, None),
        (3, 0, 0.0),
        (4, 0, 0.0),
        (4, 1, 0.0),
        (5, 0, 0.0),
    ],
    "ur": [
        (0, 2, None),
        (1, 2, 0.0),
        (2, 2, 0.0),
        (3, 2, None),
        (4, 2, None),
        (5, 2, 0.0),
        (0, 0, 0.0),
        (3, 0, 0.0),
        (4, 0, 0.0),
        (5, 0, 0.0),
    ],
}
NEAR_STRUCTURE = (0.01, 0.05)  # [m, rad]: how far a (calibrated) DH row may lie from its class


def nominal_structure(dh, structure: str, source: str = "<robot>") -> np.ndarray:
    """The DH rows (6, 4) [m, rad] with the entries that define `structure` ('opw' or 'ur') set
    exactly (twists to 0 or the nearest +-pi/2, offsets to 0); a ServoarmError if an entry lies
    farther than NEAR_STRUCTURE from it, since then the closed form is no good seed."""
    nominal = np.array(dh, float)
    for row, col, value in _STRUCTURE[structure]:
        target = value if value is not None else np.copysign(np.pi / 2, nominal[row, col])
        if abs(nominal[row, col] - target) > NEAR_STRUCTURE[col == 2]:
            name = ("a", "d", "alpha")[col]
            raise ServoarmError(
                f"{source}: DH row {row + 1} {name} = {nominal[row, col]:.6g} is too far from "
                f"{target:.6g} for the '{structure}' structure (allowed "
                f"{NEAR_STRUCTURE[col == 2]:g} {'rad' if col == 2 else 'm'})"
            )
        nominal[row, col] = target
    return nominal


def _frame_matrix(frame: FrameSpec, length: float, angle: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = np.asarray(frame.position) * length
    if frame.rotation is not None:
        r = frame.rotation
        t[:3, :3] = (
            rotation_from_angles(np.asarray(r.angles) * angle, r.angle_set)
            if r.angles is not None
            else rotation_from_quaternion(r.quaternion_wxyz)
        )
    return t


@dataclass(frozen=True)
class IKSolution:
    """One IK solution. joints: DH angles [rad]; controller_joints: the controller's [rad].

    arm, elbow, flip are the paper's configuration flags (-1 or +1; None for the numerical
    solver). flags lists the conditions found (singularities, limits); status is the most
    severe of them or "ok".
    """

    joints: np.ndarray
    controller_joints: np.ndarray
    arm: Optional[int]
    elbow: Optional[int]
    flip: Optional[int]
    flags: tuple[str, ...]

    @property
    def status(self) -> str:
        return self.flags[0] if self.flags else "ok"

    @property
    def usable(self) -> bool:
        return not ({"branch_unreachable", "out_of_limits"} & set(self.flags))

    def to_dict(self) -> dict:
        return {
            "joints": self.joints.tolist(),
            "controller_joints": self.controller_joints.tolist(),
            "arm": self.arm,
            "elbow": self.elbow,
            "flip": self.flip,
            "status": self.status,
            "flags": list(self.flags),
        }


_ALL_BRANCHES = tuple(range(8))


@functools.lru_cache(maxsize=1024)
def _usable_branches(status: bytes) -> tuple[int, ...]:
    """The branches whose status byte has no unusable bit (few distinct patterns occur: memoised)."""
    return tuple(b for b, bits in enumerate(status) if not bits & _UNUSABLE)


def _solution(joints, controller_joints, arm, elbow, flip, flags) -> IKSolution:
    """IKSolution(...) in one update of its __dict__: the frozen dataclass's __init__ sets the six
    fields one by one through object.__setattr__, which costs more than the IK itself."""
    solution = object.__new__(IKSolution)
    solution.__dict__.update(
        joints=joints, controller_joints=controller_joints, arm=arm, elbow=elbow, flip=flip, flags=flags
    )
    return solution


class IKResult:
    """The IK of one pose. reach: "reachable", "beyond_reach", "inside_reach",
    "inside_shoulder_offset", or "not_converged" (numerical solver). solutions: the IKSolution
    list. reference: the DH joint vector [rad] whose 2*pi turns the solutions keep.

    Read-only. A result of the closed-form IK keeps the solver's plain arrays and the numbers of
    its branches; `select` and `nearest` work on those, and the IKSolution objects are made when
    `solutions` is first read (or the one that `nearest` returns): that keeps `Robot.ik` near the
    cost of the C++ call itself.
    """

    def __init__(self, reach: str, solutions: list[IKSolution], reference: Optional[np.ndarray]):
        self.__dict__.update(reach=reach, _solutions=list(solutions), _reference=reference, _branches=None)

    @classmethod
    def _of_branches(cls, reach: str, reference, q, status: bytes, branches: tuple[int, ...]) -> IKResult:
        """A reachable result of the given branches (numbers 0..7, see BRANCH_FLAGS) out of the 8 in
        q (2, 8, 6) [rad] (their DH angles, then their controller angles) with their status bits,
        its solutions made on first use; reference None stands for 0."""
        result = object.__new__(cls)
        result.__dict__.update(reach=reach, _solutions=None, _reference=reference, _branches=(q, status, branches))
        return result

    def __setattr__(self, name, value):
        raise AttributeError(f"IKResult is read-only: cannot set {name!r}")

    @property
    def reference(self) -> np.ndarray:
        if self._reference is None:
            self.__dict__["_reference"] = np.zeros(6)
        return self._reference

    def _made(self, b: int) -> IKSolution:
        q, status, _ = self._branches
        return _solution(q[0, b], q[1, b], *_BRANCH_CONFIGURATION[b], _FLAG_NAMES[status[b]])

    @property
    def solutions(self) -> list[IKSolution]:
        if self._solutions is None:
            self.__dict__["_solutions"] = [self._made(b) for b in self._branches[2]]
        return self._solutions

    def __repr__(self) -> str:
        return f"IKResult(reach={self.reach!r}, solutions={self.solutions!r}, reference={self.reference!r})"

    def select(self, arm: Optional[int] = None, elbow: Optional[int] = None, flip: Optional[int] = None) -> IKResult:
        """The result with only the solutions whose flags match the given ones (None matches any)."""

        def wanted(configuration) -> bool:
            return (
                (arm is None or configuration[0] == arm)
                and (elbow is None or configuration[1] == elbow)
                and (flip is None or configuration[2] == flip)
            )

        if self._solutions is None:
            q, status, branches = self._branches
            return IKResult._of_branches(
                self.reach, self._reference, q, status, tuple(b for b in branches if wanted(_BRANCH_CONFIGURATION[b]))
            )
        return IKResult(self.reach, [s for s in self.solutions if wanted((s.arm, s.elbow, s.flip))], self._reference)

    def nearest(self) -> Optional[IKSolution]:
        """The usable solution nearest to the reference (sum of squared joint differences), or None.
        To be near another joint vector, solve with it as the reference."""
        if self._solutions is None:
            q, status, branches = self._branches
            usable = [b for b in branches if not status[b] & _UNUSABLE]
            if len(usable) < 2:
                return self._made(usable[0]) if usable else None
            distance = ((q[0] - self.reference) ** 2).sum(axis=1)  # of all 8: cheaper than picking rows first
            return self._made(min(usable, key=distance.__getitem__))
        usable = [s for s in self.solutions if s.usable]
        return min(usable, key=lambda s: float(np.sum((s.joints - self.reference) ** 2)), default=None)


@dataclass(frozen=True)
class IKBatch:
    """IK of N poses: q (N, 8, 6) DH angles [rad], status (N, 8) bit flags (servoarm._core's
    WRIST_SINGULAR, ...), reach (N,) codes (0 reachable, 1 beyond reach, 2 inside reach, 3 inside
    the shoulder offset), and the reference (N, 6) or (1, 6) [rad] the angles were turned to.

    Branch b carries the flags BRANCH_FLAGS[b] = (ARM, ELBOW, FLIP). Every value is finite; where
    a pose is unreachable q is 0 and every branch is flagged BRANCH_UNREACHABLE.
    """

    q: np.ndarray
    status: np.ndarray
    reach: np.ndarray
    reference: np.ndarray

    @property
    def usable(self) -> np.ndarray:
        """(N, 8) bool: the branch reaches the pose inside the joint limits."""
        return (self.reach[:, None] == 0) & ((self.status & _UNUSABLE) == 0)

    def nearest(self) -> tuple[np.ndarray, np.ndarray]:
        """Per pose the usable branch nearest to the reference: returns q (N, 6) [rad] and the
        branch index (N,), -1 (and q = 0) where none is usable."""
        dist = np.sum((self.q - self.reference[:, None, :]) ** 2, axis=2)
        dist = np.where(self.usable, dist, np.inf)
        index = np.argmin(dist, axis=1)
        found = np.isfinite(dist[np.arange(len(index)), index])
        q = np.where(found[:, None], self.q[np.arange(len(index)), index], 0.0)
        return q, np.where(found, index, -1)


class Robot:
    """A six-axis robot loaded from a robot file.

    Attributes (SI, DH angles): dh (6, 4) rows [a m, d m, alpha rad, theta_offset rad];
    base, tool (4, 4); lower, upper [rad]; velocity [rad/s]; acceleration [rad/s^2];
    jerk [rad/s^3] or None; controller_sign, controller_offset [rad].

    Parameters
    ----------
    spec : servoarm.model.robotfile.RobotSpec
        The validated robot file (DH rows or OPW parameters, frames, joints, dynamics), in the
        units its ``units`` block names; they are converted to SI here.
    source : str
        Where the spec came from (a file path), named in messages.
    """

    def __init__(self, spec: RobotSpec, source: str = "<robot>"):
        self.spec = spec
        self.source = source
        self.name = spec.name
        self.description = spec.description
        length = 1e-3 if spec.units.length == "mm" else 1.0
        angle = np.pi / 180 if spec.units.angle == "deg" else 1.0
        kin = spec.kinematics
        if kin.dh is not None:
            self.dh = np.array([[r.a * length, r.d * length, r.alpha * angle, r.theta_offset * angle] for r in kin.dh])
            ctrl = spec.controller_joints
            self.controller_sign = np.array(ctrl.sign if ctrl else [1] * 6, float)
            self.controller_offset = np.array(ctrl.offset if ctrl else [0.0] * 6) * angle
        else:
            g = kin.opw.opw_kinematics_geometric_parameters
            self.dh = opw_to_dh(*(length * np.array([g.a1, g.a2, g.b, g.c1, g.c2, g.c3, g.c4])))
            sign = np.array(kin.opw.opw_kinematics_joint_sign_corrections, float)
            offset = np.array(
                [
                    o.value * (np.pi / 180 if o.unit == "deg" else 1.0 if o.unit == "rad" else angle)
                    for o in kin.opw.opw_kinematics_joint_offsets
                ]
            )
            # q_opw = q_ctrl * sign - offset and q_dh = q_opw, so q_ctrl = sign * q_dh + sign * offset.
            self.controller_sign, self.controller_offset = sign, sign * offset
        self.base = _frame_matrix(spec.base, length, angle)
        self.tool = _frame_matrix(spec.tool, length, angle)
        self.joint_names = [j.name for j in spec.joints]
        lower, upper = [], []
        for i, j in enumerate(spec.joints):
            if j.position_dh is not None:
                lo, hi = np.array(j.position_dh) * angle
            else:
                lo, hi = sorted(self._dh_from_controller_joint(i, np.array(j.position_controller) * angle))
            lower.append(lo)
            upper.append(hi)
        self.lower, self.upper = np.array(lower), np.array(upper)
        self.velocity = np.array([j.velocity for j in spec.joints]) * angle
        self.acceleration = np.array([j.acceleration for j in spec.joints]) * angle
        self.jerk = (
            None if any(j.jerk is None for j in spec.joints) else np.array([j.jerk for j in spec.joints]) * angle
        )
        self.sources = dict(spec.sources)

        self.chain = _core.DHChain(self.dh, self.base, self.tool)
        self.structure = kin.structure or ("opw" if kin.opw is not None else None)
        self._ik, self.ik_method, self.analytic_ik_reason = self._closed_form_ik()
        # ik()'s one call into C++ for plain float64 arrays, with the tolerances of the Python checks.
        self._ik_single = (
            _core.SingleIK(
                self._ik, ORTHONORMAL_TOLERANCE, MAX_JOINT_ANGLE, self.controller_sign, self.controller_offset
            )
            if self._ik is not None
            else None
        )
        self.dynamics = Dynamics(self.chain, spec.dynamics) if spec.dynamics is not None else None

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_file(cls, path) -> Robot:
        """Read a robot file (``format: servoarm-robot/1``).

        Parameters
        ----------
        path : str or pathlib.Path
            The robot file.

        Returns
        -------
        Robot

        Warns
        -----
        servoarm.io.errors.ServoarmWarning
            Its joint ranges or DH lengths look like another unit's (degrees as radians,
            millimetres as metres).

        Raises
        ------
        servoarm.io.errors.ServoarmError
            The file is missing, not a robot file, or a field is outside what is allowed.
        """
        robot = cls(read_robot_spec(Path(path)), str(path))
        check_angles(np.r_[robot.lower, robot.upper], f"{path}: joint ranges")
        check_lengths(robot.dh[:, :2], f"{path}: DH lengths a, d")
        return robot

    @classmethod
    def load(cls, name_or_path: str) -> Robot:
        """A bundled robot by name, or a robot file by path.

        Parameters
        ----------
        name_or_path : str
            The name of a robot shipped with servoarm (a key of `bundled_robot_files()`), or
            the path of a robot file.

        Returns
        -------
        Robot
        """
        bundled = bundled_robot_files()
        if name_or_path in bundled:
            return cls.from_file(bundled[name_or_path])
        path = Path(name_or_path)
        if path.suffix in (".yaml", ".yml") or path.exists():
            return cls.from_file(path)
        raise ServoarmError(
            f"robot {name_or_path!r} is neither a bundled robot ({', '.join(sorted(bundled))}) nor a robot file"
        )

    def _closed_form_ik(self):
        """(solver or None, method name, reason why there is none): the OPW or UR closed form if
        the DH rows are exactly of the class, else the closed form of the nominal structure refined
        by Newton if the file names the class (a calibrated robot), else None (numerical IK)."""
        opw_reason = _core.analytic_ik_incompatibility(self.chain)
        if self.structure in (None, "opw") and not opw_reason:
            return _core.AnalyticIK(self.chain, self.lower, self.upper), "opw closed form", ""
        if self.structure == "ur" and not _core.ur_ik_incompatibility(self.chain):
            return _core.URIK(self.chain, self.lower, self.upper), "ur closed form", ""
        if self.structure is None:
            return None, "numerical", opw_reason
        nominal = _core.DHChain(nominal_structure(self.dh, self.structure, self.source), self.base, self.tool)
        return (
            _core.RefinedIK(self.chain, nominal, self.structure, self.lower, self.upper),
            f"{self.structure} closed form refined by Newton",
            "",
        )

    # -- joint angles -------------------------------------------------------------------------

    @property
    def analytic(self) -> bool:
        """Whether a closed-form IK with configuration flags applies.

        Returns
        -------
        bool
            True for the OPW or UR closed form, exact or refined by Newton (`ik_method`
            says which); False if only the numerical IK applies (`analytic_ik_reason` says why).
        """
        return self._ik is not None

    def controller_from_dh(self, q) -> np.ndarray:
        """Controller joint angles from DH angles: sign * q + offset per joint.

        Parameters
        ----------
        q : array_like (..., 6)
            DH joint angles [rad].

        Returns
        -------
        numpy.ndarray (..., 6)
            The controller's joint angles [rad].
        """
        return self.controller_sign * np.asarray(q, float) + self.controller_offset

    def dh_from_controller(self, q_controller) -> np.ndarray:
        """DH joint angles from controller angles: (q_controller - offset) * sign per joint.

        Parameters
        ----------
        q_controller : array_like (..., 6)
            The controller's joint angles [rad].

        Returns
        -------
        numpy.ndarray (..., 6)
            DH joint angles [rad].
        """
        return self.controller_sign * (np.asarray(q_controller, float) - self.controller_offset)

    def _dh_from_controller_joint(self, joint: int, value):
        return self.controller_sign[joint] * (np.asarray(value, float) - self.controller_offset[joint])

    def require_dynamics(self) -> Dynamics:
        """The robot's dynamics, for the callers that need them.

        Returns
        -------
        servoarm.model.dynamics.Dynamics
            The multi-body model, drives and sample times (with the payload, if any).

        Raises
        ------
        servoarm.io.errors.ServoarmError
            The robot file has no ``dynamics`` block.
        """
        if self.dynamics is None:
            raise ServoarmError(
                f"robot {self.name} ({self.source}) has no 'dynamics' block: masses, inertias "
                "and drives are needed here"
            )
        return self.dynamics

    def with_payload(self, payload) -> Robot:
        """The same robot with another payload; this one stays as it is.

        Parameters
        ----------
        payload : servoarm.model.dynamics.BodyInertia or None
            Mass [kg], centre of mass (3,) [m] and inertia (3, 3) about it [kg m^2], in the
            flange frame (DH frame 6); None for no payload.

        Returns
        -------
        Robot
            A shallow copy that shares everything but the dynamics' payload.

        Raises
        ------
        servoarm.io.errors.ServoarmError
            The robot has no dynamics, or the payload's values are not finite, of the wrong
            shapes, or its mass is negative.
        """
        other = copy.copy(self)
        other.dynamics = self.require_dynamics().with_payload(payload)
        return other

    def within_limits(self, q, tolerance: float = 1e-9) -> np.ndarray:
        """Whether joint vectors lie inside the joint limits.

        Parameters
        ----------
        q : array_like (..., 6)
            DH joint angles [rad].
        tolerance : float
            Slack [rad] on each limit.

        Returns
        -------
        numpy.ndarray (...,) of bool
            True where every joint lies in [lower - tolerance, upper + tolerance].
        """
        q = np.asarray(q, float)
        return np.all((q >= self.lower - tolerance) & (q <= self.upper + tolerance), axis=-1)

    # -- forward kinematics -------------------------------------------------------------------

    def checked_joints(self, q, name="q", single=False) -> np.ndarray:
        """Joint angles checked as input.

        Parameters
        ----------
        q : array_like (..., 6)
            Joint angles [rad].
        name : str
            The argument's name in messages.
        single : bool
            Require exactly one joint vector, shape (6,).

        Returns
        -------
        numpy.ndarray (..., 6), or (6,) if `single`
            `q` as a float array.

        Raises
        ------
        servoarm.io.errors.ServoarmError
            Naming `name`: not numbers, a wrong shape, a NaN or Inf, or an angle beyond
            +-MAX_JOINT_ANGLE.
        """
        arr = real_array_or_none(q)
        if arr is None:
            raise ServoarmError(f"{name}: {shown(q)} is not a vector of 6 joint angles")
        if single and arr.shape != (6,):
            raise ServoarmError(f"{name}: shape {arr.shape} is not (6,): one joint vector is expected")
        if arr.shape[-1:] != (6,):
            raise ServoarmError(f"{name}: shape {arr.shape} must end in 6 joint angles")
        if not np.all(np.isfinite(arr)):
            raise ServoarmError(f"{name}: has a non-finite value (NaN or Inf)")
        if np.abs(arr).max(initial=0.0) > MAX_JOINT_ANGLE:
            raise ServoarmError(
                f"{name}: {np.abs(arr).max():g} rad is beyond +-{MAX_JOINT_ANGLE:g} rad, no joint angle"
            )
        return arr

    def fk(self, q) -> Pose:
        """Forward kinematics of one joint vector.

        Parameters
        ----------
        q : array_like (6,)
            DH joint angles [rad].

        Returns
        -------
        Pose
            The TCP pose (base, DH chain and tool) in the world frame.
        """
        parts = self._single_call(_core.fk_single, q)
        if parts is not None:
            return Pose._unchecked(*parts)
        t = self.chain.tcp(self.checked_joints(q, single=True))  # refuses q with the reason
        return Pose(t[:3, 3].copy(), t[:3, :3].copy())

    def fk_batch(self, q) -> np.ndarray:
        """Forward kinematics of many joint vectors.

        Parameters
        ----------
        q : array_like (N, 6)
            DH joint angles [rad] (any shape (..., 6) is taken as its N rows).

        Returns
        -------
        numpy.ndarray (N, 4, 4)
            The TCP transforms in the world frame, position [m].
        """
        return self.chain.tcp_batch(np.ascontiguousarray(self.checked_joints(q).reshape(-1, 6)))

    def frames(self, q) -> np.ndarray:
        """The frames of the chain at one joint vector.

        Parameters
        ----------
        q : array_like (6,)
            DH joint angles [rad].

        Returns
        -------
        numpy.ndarray (8, 4, 4)
            World transforms, position [m]: the base (DH frame 0), DH frames 1 to 6 (6 is the
            flange), and the TCP.
        """
        return self.chain.frames(self.checked_joints(q, single=True))

    def jacobian(self, q) -> np.ndarray:
        """The geometric Jacobian of the TCP at one joint vector.

        Parameters
        ----------
        q : array_like (6,)
            DH joint angles [rad].

        Returns
        -------
        numpy.ndarray (6, 6)
            J with [v; omega] = J q_dot in the world frame: rows 0-2 the TCP's linear velocity
            [m/s], rows 3-5 its angular velocity [rad/s], per joint rate [rad/s] (one column per
            joint).
        """
        j = self._single_call(_core.jacobian_single, q)
        return j if j is not None else self.chain.jacobian(self.checked_joints(q, single=True))

    def _single_call(self, call, q):
        """call(chain, q, MAX_JOINT_ANGLE), a single call of _core that checks q in C++ and gives
        None unless q is a valid float64 array (6,): with q as given, else with what numpy makes
        of it (a list, another dtype); None if that fails the checks too."""
        out = call(self.chain, q, MAX_JOINT_ANGLE)
        return out if out is not None else call(self.chain, as_plain_float64(q), MAX_JOINT_ANGLE)

    # -- inverse kinematics -------------------------------------------------------------------

    def checked_poses(self, poses, single=False) -> np.ndarray:
        """TCP poses checked as input.

        Parameters
        ----------
        poses : Pose or array_like (4, 4) or (N, 4, 4)
            Homogeneous transforms, position [m]: rotation part a proper rotation matrix, last
            row [0, 0, 0, 1].
        single : bool
            Require exactly one pose.

        Returns
        -------
        numpy.ndarray (N, 4, 4), or (1, 4, 4) if `single`
            A contiguous float array of the transforms.

        Raises
        ------
        servoarm.io.errors.ServoarmError
            Not numbers, a wrong shape, a NaN or Inf, a wrong last row or no rotation matrix.
        """
        if isinstance(poses, Pose):
            return poses.matrix[None]
        name = "pose" if single else "poses"
        try:
            t = np.asarray(poses, dtype=float)
        except (TypeError, ValueError):
            raise ServoarmError(f"{name}: {poses!r} is not an array of 4x4 transforms") from None
        if t.shape == (4, 4):
            t = t[None]
        if t.ndim != 3 or t.shape[1:] != (4, 4) or (single and len(t) != 1):
            raise ServoarmError(f"{name}: shape {t.shape} is not {'(4, 4)' if single else '(N, 4, 4)'}")
        if not np.all(np.isfinite(t)):
            raise ServoarmError(f"{name}: has a non-finite value (NaN or Inf)")
        bad = np.flatnonzero(np.abs(t[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1) > 1e-12)
        if len(bad):
            raise ServoarmError(f"{name}: pose {bad[0]} has the last row {t[bad[0], 3].tolist()}, not [0, 0, 0, 1]")
        check_rotation(t[:, :3, :3], f"{name} (rotation part)")
        return np.ascontiguousarray(t)

    def ik_batch(self, poses, reference=None) -> IKBatch:
        """All 8 branches of the closed-form IK of many poses.

        Parameters
        ----------
        poses : Pose or array_like (4, 4) or (N, 4, 4)
            TCP poses in the world frame, position [m].
        reference : array_like (6,) or (N, 6), optional
            DH joint angles [rad]: each angle is the 2*pi turn nearest to it inside the limits,
            and at singularities the free angle is taken from it (None: 0).

        Returns
        -------
        IKBatch
            q (N, 8, 6) [rad], status bits (N, 8) and reach codes (N,); branch b has the
            configuration BRANCH_FLAGS[b] = (ARM, ELBOW, FLIP).

        Raises
        ------
        servoarm.io.errors.ServoarmError
            The robot has no closed-form IK (see `analytic`), or an input is invalid.
        """
        if not self.analytic:
            raise ServoarmError(f"robot {self.name}: no analytic IK ({self.analytic_ik_reason}); use ik()")
        t = self.checked_poses(poses)
        ref = np.zeros((1, 6)) if reference is None else self.checked_joints(reference, "reference").reshape(-1, 6)
        if len(ref) not in (1, len(t)):
            raise ServoarmError(f"reference: {len(ref)} rows for {len(t)} poses; give 1 or {len(t)}")
        q, status, reach = self._ik.solve_batch(t, np.ascontiguousarray(ref))
        return IKBatch(q, status, reach, np.broadcast_to(ref, (len(t), 6)))

    def branches_of(self, q, poses=None) -> tuple[np.ndarray, np.ndarray]:
        """The IK branch each joint vector lies on.

        Parameters
        ----------
        q : array_like (N, 6)
            DH joint angles [rad].
        poses : array_like (N, 4, 4), optional
            Their TCP poses, if known (None: computed by `fk_batch`).

        Returns
        -------
        branch : numpy.ndarray (N,) of uint8
            The branch whose solution is nearest to q: an index into BRANCH_FLAGS.
        status : numpy.ndarray (N,) of uint8
            That branch's IK status bits (servoarm._core's WRIST_SINGULAR, ...).

        Raises
        ------
        servoarm.io.errors.ServoarmError
            The robot has no closed-form IK (see `analytic`), or an input is invalid.
        """
        q = self.checked_joints(q, "q").reshape(-1, 6)
        batch = self.ik_batch(self.fk_batch(q) if poses is None else poses, q)
        branch = np.argmin(np.sum((batch.q - q[:, None]) ** 2, axis=2), axis=1).astype(np.uint8)
        return branch, batch.status[np.arange(len(q)), branch]

    def ik_track(self, poses, start, max_step: float):
        """IK along a path of poses with configuration continuity (closed-form IK only).

        Each pose takes the usable solution (reachable, inside the limits) nearest to the
        previous pose's, the first pose the one nearest to `start`.

        Parameters
        ----------
        poses : Pose or array_like (4, 4) or (N, 4, 4)
            TCP poses in the world frame, position [m].
        start : array_like (6,)
            DH joint angles [rad] the path starts from.
        max_step : float
            The largest change [rad] of any joint from one pose to the next.

        Returns
        -------
        q : numpy.ndarray (N, 6)
            DH joint angles [rad]; 0 from the first pose not solved on.
        branch : numpy.ndarray (N,) of uint8
            The branch of each solution (an index into BRANCH_FLAGS).
        status : numpy.ndarray (N,) of uint8
            Its IK status bits (servoarm._core's WRIST_SINGULAR, ...).
        solved : int
            How many poses were solved: fewer than N where a pose has no usable solution or
            where the nearest one jumps by more than `max_step` in a joint.

        Raises
        ------
        servoarm.io.errors.ServoarmError
            The robot has no closed-form IK (see `analytic`), or an input is invalid.
        """
        if not self.analytic:
            raise ServoarmError(f"robot {self.name}: no analytic IK ({self.analytic_ik_reason})")
        return self._ik.track(self.checked_poses(poses), self.checked_joints(start, "start", single=True), max_step)

    def ik(self, pose, reference=None, include_unusable: bool = False) -> IKResult:
        """The inverse kinematics of one pose.

        With a closed-form IK (`analytic`) it gives every branch that reaches the pose inside
        the joint limits, in branch order; else the numerical IK's one solution, from
        `reference` and then from 20 fixed pseudo-random starts.

        Parameters
        ----------
        pose : Pose or array_like (4, 4)
            The TCP pose in the world frame, position [m].
        reference : array_like (6,), optional
            DH joint angles [rad] (None: 0). It picks each angle's 2*pi turn and, at
            singularities, the free angle; the numerical IK starts from it.
        include_unusable : bool
            Also give the branches flagged branch_unreachable or out_of_limits (all 8 of a
            reachable pose).

        Returns
        -------
        IKResult
            reach: "reachable", "beyond_reach", "inside_reach", "inside_shoulder_offset" (no
            solution), or "not_converged" (numerical IK). Each IKSolution has the DH and
            controller joints [rad], ARM, ELBOW, FLIP (-1 or +1; None from the numerical IK)
            and its flags, most severe first: branch_unreachable (this ARM branch cannot
            reach the wrist centre), out_of_limits (no 2*pi turn of some joint is inside its
            limits), shoulder_singular (wrist centre on axis 1, or on the
            shoulder-offset cylinder), elbow_singular (elbow
            stretched or folded), wrist_singular (axes 4 and 6 aligned: only theta4 +- theta6
            is determined); status is the first of them or "ok". `nearest()` gives the usable
            solution nearest to the reference.
        """
        single, plain_reference = self._ik_single_call(pose, reference), reference
        if single is None and self._ik_single is not None:  # lists, other dtypes: as float64 arrays
            plain_reference = None if reference is None else as_plain_float64(reference)
            single = self._ik_single_call(pose if isinstance(pose, Pose) else as_plain_float64(pose), plain_reference)
        if single is not None:
            q_all, status_all, reach_code = single
            if reference is not None:  # the caller's array or a conversion: the result keeps its own
                reference = plain_reference.copy()
            if reach_code:
                return IKResult(_REACH[reach_code], [], reference)
            return IKResult._of_branches(
                "reachable",
                reference,
                q_all,
                status_all,
                _ALL_BRANCHES if include_unusable else _usable_branches(status_all),
            )
        pose = self.checked_poses(pose, single=True)
        reference = np.zeros(6) if reference is None else self.checked_joints(reference, "reference", single=True)
        if not self.analytic:
            return self._ik_numeric(pose, reference)
        q_all, status_all, reach_code = self._ik.solve_batch(pose, reference[None])  # both checked above
        if reach_code[0]:
            return IKResult(_REACH[int(reach_code[0])], [], reference)
        status_all = status_all[0].tobytes()
        q_all = np.stack([q_all[0], self.controller_from_dh(q_all[0])])  # as SingleIK gives them
        return IKResult._of_branches(
            "reachable",
            reference,
            q_all,
            status_all,
            _ALL_BRANCHES if include_unusable else _usable_branches(status_all),
        )

    def _ik_single_call(self, pose, reference):
        """ik()'s one call into C++ (the pose and reference checked there), or None: for a pose
        or reference that is no plain float64 array, or fails a check, or without a closed form."""
        if self._ik_single is None:
            return None
        if isinstance(pose, Pose):
            return self._ik_single(pose.position, pose.rotation, reference)
        return self._ik_single(None, pose, reference)

    def ik_numeric(self, pose, q0, max_iterations: int = 200, tolerance: float = 1e-12):
        """Damped least squares IK from one start, for any DH chain; the joints are kept
        inside their limits.

        Parameters
        ----------
        pose : Pose or array_like (4, 4)
            The TCP pose in the world frame, position [m].
        q0 : array_like (6,)
            The start, DH joint angles [rad] (clipped to the limits).
        max_iterations : int
            The most iterations (each a damped step, kept only where it lowers the error).
        tolerance : float
            Converged when the position error [m] and the rotation error [rad] are both at most
            this.

        Returns
        -------
        q : numpy.ndarray (6,)
            DH joint angles [rad], the last iterate.
        converged : bool
            Whether both errors reached `tolerance`.
        iterations : int
            The iterations done.
        position_error : float
            The distance of the TCP from the pose at `q` [m].
        rotation_error : float
            The angle of the rotation from the TCP's orientation to the pose's at `q` [rad].
        """
        t = self.checked_poses(pose, single=True)[0]
        return _core.solve_numeric(
            self.chain, self.lower, self.upper, t, self.checked_joints(q0, "q0", single=True), max_iterations, tolerance
        )

    def _ik_numeric(self, pose, reference) -> IKResult:
        # Start from the reference, then from fixed pseudo-random joint vectors (deterministic).
        starts = [reference]
        rng = np.random.default_rng(0)
        starts += list(rng.uniform(self.lower, self.upper, (20, 6)))
        for q0 in starts:
            q, converged, _, _, _ = self.ik_numeric(pose, q0)
            if converged:
                return IKResult(
                    "reachable", [IKSolution(q, self.controller_from_dh(q), None, None, None, ())], reference
                )
        return IKResult("not_converged", [], reference)

    # -- printing -----------------------------------------------------------------------------

    def __str__(self) -> str:
        deg = 180 / np.pi
        lines = [
            f"{self.name}: {self.description}".rstrip(": "),
            f"IK: {self.ik_method if self.analytic else 'numerical (' + self.analytic_ik_reason + ')'}",
            "DH (standard)  a [m]     d [m]   alpha [deg] theta_off [deg]",
            *(
                f"  {i + 1}      {r[0]:9.5f} {r[1]:9.5f} {r[2] * deg:10.3f} {r[3] * deg:12.3f}"
                for i, r in enumerate(self.dh)
            ),
            "joint  DH range [deg]       controller = sign*DH + offset [deg]  vel [deg/s]  acc [deg/s^2]",
        ]
        for i, name in enumerate(self.joint_names):
            lines.append(
                f"  {name:4} [{self.lower[i] * deg:8.2f}, {self.upper[i] * deg:8.2f}]   "
                f"sign {int(self.controller_sign[i]):+d}  offset {self.controller_offset[i] * deg:8.2f}"
                f"          {self.velocity[i] * deg:7.1f}  {self.acceleration[i] * deg:10.1f}"
            )
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, source={self.source!r})"


def bundled_robot_files() -> dict[str, Path]:
    """Name -> path of the robot files shipped with servoarm."""
    folder = resources.files("servoarm.model") / "robots"
    return {p.name.removesuffix(".yaml"): Path(str(p)) for p in folder.iterdir() if p.name.endswith(".yaml")}
