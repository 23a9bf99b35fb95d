"""The setpoint generator: PTP, LIN, CIRC and path moves with velocity profiles, sampled every
T_Ax, and the inverse transformation along the path.

Units: m, rad, s. A move's geometry is a path with a scalar parameter s (arc length [m] for
LIN, CIRC and paths; the rotation angle [rad] for a pure reorientation; the fraction 0..1 of the
joint move for PTP). A rest-to-rest profile moves s under its limits; Ruckig gives the
time-optimal jerk-limited one, "trapezoid" the acceleration-limited one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..io.errors import ServoarmError
from ..kinematics.poses import Pose, rotation_angle
from ..model.robot import BRANCH_FLAGS, Robot

PROFILES = ("ruckig", "trapezoid", "quintic")


# -- profiles -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Profile:
    """A rest-to-rest motion of s from 0 to `length` in phases of constant jerk: phase i lasts
    durations[i] [s], starts in state (p0, v0, a0)[i] and has jerk[i]."""

    length: float
    durations: np.ndarray
    jerk: np.ndarray
    p0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.durations.sum())

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(s, s', s'', s''') at times t [s]; before 0 at rest at 0, after the end at rest at length."""
        t = np.asarray(t, float)
        starts = np.concatenate([[0.0], np.cumsum(self.durations)])
        i = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.durations) - 1)
        dt = np.clip(t, 0.0, self.duration) - starts[i]
        j, a, v, p = self.jerk[i], self.a0[i], self.v0[i], self.p0[i]
        pos = p + v * dt + a * dt**2 / 2 + j * dt**3 / 6
        vel = v + a * dt + j * dt**2 / 2
        acc = a + j * dt
        done = t >= self.duration
        return (np.where(done, self.length, pos), np.where(done, 0.0, vel), np.where(done, 0.0, acc),
                np.where(done | (t < 0), 0.0, j))


PROFILE_LIMITS = (1e-9, 1e12)  # SI: the range of a profile's speed, acceleration and jerk limits


def _check_limits(length, v, a, jerk=None):
    low, high = PROFILE_LIMITS
    for name, value in (("speed", v), ("acceleration", a), ("jerk", jerk)):
        if value is not None and not (np.isfinite(value) and low <= value <= high):
            raise ServoarmError(f"profile {name} limit {value!r} must lie in [{low:g}, {high:g}]")
    if not (np.isfinite(length) and length >= 0):
        raise ServoarmError(f"profile length {length!r} must be finite and >= 0")


def ruckig_profile(length: float, v: float, a: float, jerk: float) -> Profile:
    """The time-optimal jerk-limited rest-to-rest profile (Ruckig) over `length`."""
    from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

    _check_limits(length, v, a, jerk)
    if length == 0:
        return Profile(0.0, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [float(length)]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [float(v)], [float(a)], [float(jerk)]
    traj = Trajectory(1)
    try:
        result = Ruckig(1).calculate(inp, traj)
    except RuckigError as exc:  # limits it cannot work with
        raise ServoarmError(f"Ruckig found no profile for length {length:g} with limits {v:g}, {a:g}, {jerk:g} "
                            f"({str(exc).strip() or type(exc).__name__})") from None
    if result not in (Result.Working, Result.Finished):
        raise ServoarmError(f"Ruckig found no profile for length {length:g} with limits {v:g}, {a:g}, {jerk:g} ({result})")
    p = traj.profiles[0][0]
    return Profile(float(length), np.array(p.t), np.array(p.j), np.array(p.p[:-1]), np.array(p.v[:-1]),
                   np.array(p.a[:-1]))


def trapezoid_profile(length: float, v: float, a: float) -> Profile:
    """The acceleration-limited rest-to-rest profile (trapezoidal speed) over `length`."""
    _check_limits(length, v, a)
    if length == 0:
        return Profile(0.0, np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
    v = min(v, np.sqrt(length * a))  # a triangle if the top speed is not reached
    t_acc = v / a
    t_const = max(length / v - t_acc, 0.0)
    s_acc = 0.5 * a * t_acc**2
    return Profile(float(length), np.array([t_acc, t_const, t_acc]), np.zeros(3), np.array([0.0, s_acc, length - s_acc]),
                   np.array([0.0, v, v]), np.array([a, 0.0, -a]))


@dataclass(frozen=True)
class QuinticProfile:
    """The rest-to-rest quintic s = L (10 x^3 - 15 x^4 + 6 x^5), x = t / duration: smooth in
    acceleration and jerk-limited, but not time-optimal. Its duration is the shortest that keeps
    the peaks 1.875 L/T, (10/sqrt 3) L/T^2 and 60 L/T^3 within the limits."""

    length: float
    duration: float

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, float)
        if self.duration == 0:
            z = np.zeros_like(t)
            return np.full_like(t, self.length), z, z, z
        T, L = self.duration, self.length
        x = np.clip(t / T, 0.0, 1.0)
        inside = (t > 0) & (t < T)
        s = L * (10 * x**3 - 15 * x**4 + 6 * x**5)
        v = L / T * (30 * x**2 - 60 * x**3 + 30 * x**4)
        a = L / T**2 * (60 * x - 180 * x**2 + 120 * x**3)
        j = L / T**3 * (60 - 360 * x + 360 * x**2)
        return s, np.where(inside, v, 0.0), np.where(inside, a, 0.0), np.where(inside, j, 0.0)


def quintic_profile(length: float, v: float, a: float, jerk: float) -> QuinticProfile:
    _check_limits(length, v, a, jerk)
    duration = max(1.875 * length / v, np.sqrt(10 / np.sqrt(3) * length / a), np.cbrt(60 * length / jerk))
    return QuinticProfile(float(length), float(duration))


@dataclass(frozen=True)
class WarpedProfile:
    """A profile run slower where needed: at its own time tau it runs k(tau) >= 1 times slower,
    so real time is t(tau) = integral of k. tau [s] and k on a grid; k varies slowly (its
    envelope is smoothed), so the speeds scale by 1/k and the accelerations nearly by 1/k^2."""

    base: object
    tau: np.ndarray
    k: np.ndarray

    @property
    def length(self) -> float:
        return self.base.length

    @property
    def _t(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum((self.k[1:] + self.k[:-1]) / 2 * np.diff(self.tau))])

    @property
    def duration(self) -> float:
        return float(self._t[-1] + max(self.base.duration - self.tau[-1], 0.0))

    def sample(self, t):
        t = np.asarray(t, float)
        times = self._t
        inside = t <= times[-1]
        tau = np.where(inside, np.interp(t, times, self.tau), self.tau[-1] + (t - times[-1]))
        k = np.where(inside, np.interp(t, times, self.k), 1.0)
        s, sd, sdd, sddd = self.base.sample(tau)
        return s, sd / k, sdd / k**2, sddd / k**3


def make_profile(kind: str, length: float, v: float, a: float, jerk: float):
    """A rest-to-rest profile over `length` under the limits: "ruckig" (time-optimal,
    jerk-limited), "trapezoid" (acceleration-limited), "quintic" (jerk-limited, smooth)."""
    if kind == "ruckig":
        return ruckig_profile(length, v, a, jerk)
    if kind == "trapezoid":
        return trapezoid_profile(length, v, a)
    if kind == "quintic":
        return quintic_profile(length, v, a, jerk)
    raise ServoarmError(f"profile {kind!r} is unknown; allowed: {', '.join(PROFILES)}")


# -- limits and moves -----------------------------------------------------------------------

@dataclass(frozen=True)
class CartesianLimits:
    """Path speed [m/s], acceleration [m/s^2], jerk [m/s^3] and orientation speed [rad/s]."""

    speed: float = 0.5
    acceleration: float = 2.0
    jerk: float = 20.0
    orientation_speed: float = 1.0


@dataclass(frozen=True)
class Lin:
    """A straight TCP line to `to`, orientation by SLERP. speed: path speed [m/s] (default the
    limit). blend [m]: an approximation radius: the TCP does not stop at `to` but leaves the line
    this far before it on a smooth curve into the next LIN."""

    to: Pose
    speed: Optional[float] = None
    dwell: float = 0.0
    blend: float = 0.0


@dataclass(frozen=True)
class Circ:
    """An arc through the point `via` (3,) [m] to `to`; orientation by SLERP from start to end."""

    via: np.ndarray
    to: Pose
    speed: Optional[float] = None
    dwell: float = 0.0


@dataclass(frozen=True)
class Ptp:
    """A joint move to the DH joints `joints` [rad] or to a Pose (solved in the current
    configuration, nearest); all axes arrive together. speed_factor scales the joint limits."""

    to: Pose | None = None
    joints: Optional[np.ndarray] = None
    speed_factor: float = 1.0
    dwell: float = 0.0


@dataclass(frozen=True)
class PathMove:
    """Poses (N, 4, 4) to pass through: with times (N,) [s] followed as stamped, else at the path
    speed along the polyline (position linear, orientation by SLERP between the poses)."""

    poses: np.ndarray
    times: Optional[np.ndarray] = None
    speed: Optional[float] = None
    dwell: float = 0.0


@dataclass(frozen=True)
class JointPath:
    """Joint targets (N, 6) [rad, DH] every T_Ax of the robot, followed as given from the
    current joints (its first sample is where the robot is). reference (N, 6) [rad, DH]: the
    joints these targets are meant to achieve (the path planned before a compensation); a run
    measures the TCP's deviation against them instead of against the targets."""

    joints: np.ndarray
    reference: Optional[np.ndarray] = None
    dwell: float = 0.0


# -- geometry -------------------------------------------------------------------------------

def _slerp(r0: np.ndarray, r1: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    return Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([r0, r1])))(np.clip(fraction, 0, 1)).as_matrix()


def _transforms(positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    t = np.zeros((len(positions), 4, 4))
    t[:, :3, :3], t[:, :3, 3], t[:, 3, 3] = rotations, positions, 1.0
    return t


class _CartesianPath:
    """Positions and rotations as functions of s in [0, length]."""

    length: float
    angle: float             # total rotation [rad]; subclasses define poses(s) -> (N, 4, 4)
    angle_rate: float = 0.0  # the largest rotation per length on the path [rad/m]
    curvature: float = 0.0   # the largest curvature of the path [1/m]

    def parameter_limits(self, limits: CartesianLimits, speed: Optional[float]) -> tuple[float, float, float]:
        """Limits of the derivatives of s (speed, acceleration, jerk) from the Cartesian limits
        (s is arc length, or the angle): the path speed, the orientation speed on the
        fastest-turning stretch, and on curves half the acceleration limit for v^2 kappa."""
        if self.length <= 1e-12:  # a pure reorientation: s is the angle, scaled like the path
            scale = limits.orientation_speed / limits.speed
            return limits.orientation_speed, limits.acceleration * scale, limits.jerk * scale
        v = min(limits.speed, speed) if speed else limits.speed
        if self.angle_rate > 0:
            v = min(v, limits.orientation_speed / self.angle_rate)
        if self.curvature > 0:
            v = min(v, float(np.sqrt(0.5 * limits.acceleration / self.curvature)))
        return v, limits.acceleration, limits.jerk


class _LinPath(_CartesianPath):
    def __init__(self, start: Pose, end: Pose):
        self.p0, self.p1, self.r0, self.r1 = start.position, end.position, start.rotation, end.rotation
        self.length = float(np.linalg.norm(self.p1 - self.p0))
        self.angle = float(rotation_angle(self.r0, self.r1))
        self.angle_rate = self.angle / self.length if self.length > 1e-12 else 0.0

    def poses(self, s):
        total = self.length if self.length > 1e-12 else self.angle
        f = np.clip(s / total, 0, 1) if total > 0 else np.ones_like(s)
        return _transforms(self.p0 + f[:, None] * (self.p1 - self.p0), _slerp(self.r0, self.r1, f))


class _CircPath(_CartesianPath):
    def __init__(self, start: Pose, via: np.ndarray, end: Pose):
        a, b, c = start.position, np.asarray(via, float), end.position
        ab, ac = b - a, c - a
        n = np.cross(ab, ac)
        if np.linalg.norm(n) < 1e-9 * max(np.linalg.norm(ab), np.linalg.norm(ac), 1e-9) ** 2:
            raise ServoarmError(f"CIRC: start {a.tolist()}, via {b.tolist()} and end {c.tolist()} lie on a line; "
                                "the arc is undefined")
        # The circle's centre from the two chords' perpendicular bisectors, in the plane of the points.
        centre = a + (np.dot(ac, ac) * np.cross(n, ab) + np.dot(ab, ab) * np.cross(ac, n)) / (2 * np.dot(n, n))
        self.centre, self.radius, self.normal = centre, float(np.linalg.norm(a - centre)), n / np.linalg.norm(n)
        self.u = (a - centre) / self.radius
        self.w = np.cross(self.normal, self.u)
        def angle_of(p):
            d = p - centre
            return np.arctan2(d @ self.w, d @ self.u) % (2 * np.pi)
        self.sweep = float(angle_of(c))
        self.length = self.radius * self.sweep
        self.r0, self.r1 = start.rotation, end.rotation
        self.angle = float(rotation_angle(self.r0, self.r1))
        self.angle_rate = self.angle / self.length
        self.curvature = 1.0 / self.radius

    def poses(self, s):
        f = np.clip(s / self.length, 0, 1)
        phi = f * self.sweep
        p = self.centre + self.radius * (np.cos(phi)[:, None] * self.u + np.sin(phi)[:, None] * self.w)
        return _transforms(p, _slerp(self.r0, self.r1, f))


MAX_BLENDED_TURN = 179.0  # deg: the corner curve of a reversal has a point of zero speed (a cusp)


class _BlendedPath(_CartesianPath):
    """LINs through corner poses, each corner rounded within its radius by a quadratic Bezier
    curve (control point at the corner: the tangent is continuous), traversed by arc length. The
    orientation follows each line's SLERP and, on a blend, SLERPs from its entry to its exit."""

    def __init__(self, start: Pose, targets: list[Pose], radii: list[float]):
        points = [start.position] + [t.position for t in targets]
        rots = [start.rotation] + [t.rotation for t in targets]
        pieces = []  # (kind, data, length)
        entry_point, entry_rot = points[0], rots[0]
        for i in range(1, len(points)):
            a, b = points[i - 1], points[i]
            line = b - a
            length = float(np.linalg.norm(line))
            if length <= 1e-9:
                raise ServoarmError(f"blended LIN {i}: a blended move must translate the TCP")
            r = radii[i - 1] if i < len(points) - 1 else 0.0
            nxt = points[i + 1] - b if i < len(points) - 1 else None
            # (1e-12: half a line given in mm is no more than half of it in m, whatever the rounding)
            if r > 0 and (r > 0.5 * length * (1 + 1e-12) or r > 0.5 * float(np.linalg.norm(nxt)) * (1 + 1e-12)):
                raise ServoarmError(f"LIN {i}: blend radius {r:g} m exceeds half of a line it joins")
            if r > 0:
                turn = np.degrees(np.arccos(np.clip(np.dot(line, nxt) / (length * np.linalg.norm(nxt)), -1, 1)))
                if turn > MAX_BLENDED_TURN:
                    raise ServoarmError(f"LIN {i}: the path turns back by {turn:.2f} deg at its end: a blend cannot "
                                        f"round a turn of more than {MAX_BLENDED_TURN:g} deg (its curve would stop "
                                        "there); give this move blend: 0")
            exit_point = b - r * line / length if r > 0 else b
            f_exit = 1.0 - r / length if r > 0 else 1.0
            exit_rot = _slerp(rots[i - 1], rots[i], np.array([f_exit]))[0]
            pieces.append(("line", (entry_point, exit_point, entry_rot, exit_rot)))
            if r > 0:
                nlen = float(np.linalg.norm(nxt))
                after = b + r * nxt / nlen
                after_rot = _slerp(rots[i], rots[i + 1], np.array([r / nlen]))[0]
                pieces.append(("bezier", (exit_point, b, after, exit_rot, after_rot)))
                entry_point, entry_rot = after, after_rot
            else:
                entry_point, entry_rot = b, rots[i]
        self.pieces = []
        offset, rates, curvatures = 0.0, [], []
        for kind, data in pieces:
            if kind == "line":
                length = float(np.linalg.norm(data[1] - data[0]))
                self.pieces.append((kind, data, offset, length, None))
                rates.append(rotation_angle(data[2], data[3]) / length if length > 0 else 0.0)
            else:  # arc length of the Bezier from a dense table, inverted with a spline
                from scipy.interpolate import CubicSpline
                u = np.linspace(0, 1, 2001)
                p0, p1, p2 = data[0], data[1], data[2]
                speed = np.linalg.norm(2 * (1 - u)[:, None] * (p1 - p0) + 2 * u[:, None] * (p2 - p1), axis=1)
                arc = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2 * np.diff(u))])
                length = float(arc[-1])
                self.pieces.append((kind, data, offset, length, CubicSpline(arc, u)))
                second = 2 * (p2 - 2 * p1 + p0)  # constant; the curvature is |B' x B''| / |B'|^3
                first = 2 * (1 - u)[:, None] * (p1 - p0) + 2 * u[:, None] * (p2 - p1)
                curvatures.append(float(np.max(np.linalg.norm(np.cross(first, second), axis=1) / speed**3)))
                rates.append(rotation_angle(data[3], data[4]) / length)
            offset += length
        self.length = offset
        self.angle = float(sum(rotation_angle(r0, r1) for r0, r1 in zip(rots[:-1], rots[1:])))
        self.angle_rate = max(rates)
        self.curvature = max(curvatures, default=0.0)
        self.end_rotation = rots[-1]

    def poses(self, s):
        s = np.clip(np.asarray(s, float), 0, self.length)
        pos, rot = np.zeros((len(s), 3)), np.zeros((len(s), 3, 3))
        for kind, data, offset, length, inverse in self.pieces:
            inside = (s >= offset) & (s <= offset + length)
            if not np.any(inside):
                continue
            local = s[inside] - offset
            if kind == "line":
                f = local / length
                pos[inside] = data[0] + f[:, None] * (data[1] - data[0])
                rot[inside] = _slerp(data[2], data[3], f)
            else:
                u = np.clip(inverse(local), 0, 1)
                p0, p1, p2 = data[0], data[1], data[2]
                pos[inside] = ((1 - u) ** 2)[:, None] * p0 + (2 * u * (1 - u))[:, None] * p1 + (u ** 2)[:, None] * p2
                rot[inside] = _slerp(data[3], data[4], local / length)
        return _transforms(pos, rot)


class _PolylinePath(_CartesianPath):
    def __init__(self, poses: np.ndarray):
        self.positions = poses[:, :3, 3]
        self.rotations = Rotation.from_matrix(poses[:, :3, :3])
        steps = np.linalg.norm(np.diff(self.positions, axis=0), axis=1)
        if np.any(steps <= 1e-12):
            raise ServoarmError("path: two successive poses at the same position; each step must move the TCP")
        self.s_points = np.concatenate([[0.0], np.cumsum(steps)])
        self.length = float(self.s_points[-1])
        angles = (self.rotations[:-1].inv() * self.rotations[1:]).magnitude()
        self.angle_rate = float(np.max(angles / steps)) if len(steps) else 0.0  # rad per m, the largest
        self.angle = self.angle_rate * self.length
        self.slerp = Slerp(self.s_points, self.rotations)

    def poses(self, s):
        s = np.clip(s, 0, self.length)
        p = np.stack([np.interp(s, self.s_points, self.positions[:, i]) for i in range(3)], axis=1)
        return _transforms(p, self.slerp(s).as_matrix())


# -- the plan -------------------------------------------------------------------------------

@dataclass
class Plan:
    """Setpoints every T_Ax: t (N,) [s]; move (N,) index; s, s_dot, s_ddot (path parameter and
    its derivatives, per move's unit); pose (N, 4, 4); q, qd, qdd, qddd (N, 6) DH joint angles
    [rad] and their derivatives [rad/s, rad/s^2, rad/s^3]; branch (N,) (see BRANCH_FLAGS),
    status (N,) IK status bits; events: configuration changes, singularities, slow-downs;
    reference (N, 6) [rad] or None: the joints a JointPath's targets are meant to achieve (for
    the other moves their own q)."""

    t: np.ndarray
    move: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    s_ddot: np.ndarray
    pose: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray
    branch: np.ndarray
    status: np.ndarray
    events: list[str] = field(default_factory=list)
    reference: Optional[np.ndarray] = None

    @property
    def configuration(self) -> np.ndarray:
        """(N, 3) ARM, ELBOW, FLIP per sample."""
        return BRANCH_FLAGS[self.branch]


def joint_derivatives(q: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speeds, accelerations and jerks of samples q (N, 6) every T [s] of a move that starts and
    ends at rest, by the narrowest central differences (second order), with the rest before and
    after as padding."""
    x = np.concatenate([q[:1], q[:1], q, q[-1:], q[-1:]])
    qd = (x[3:-1] - x[1:-3]) / (2 * T)
    qdd = (x[3:-1] - 2 * x[2:-2] + x[1:-3]) / T**2
    qddd = (x[4:] - 2 * x[3:-1] + 2 * x[1:-3] - x[:-4]) / (2 * T**3)
    return qd, qdd, qddd


@dataclass(frozen=True)
class _BlendedLins:
    """LIN moves joined by their blend radii: one path, one profile, no stop at the corners."""

    lins: tuple
    speed: Optional[float]
    dwell: float


MOVE_TYPES = (Lin, Circ, Ptp, PathMove, JointPath)


def _group_blends(moves: Sequence) -> list:
    """(index of the first move, move) pairs, each run of LINs that blend into a following LIN
    made one move."""
    if len(moves) == 0:
        raise ServoarmError("no moves to plan")
    out, run = [], []
    for i, move in enumerate(moves):
        if not isinstance(move, MOVE_TYPES):
            raise ServoarmError(f"move {i + 1}: {type(move).__name__} is no move (Lin, Circ, Ptp, PathMove, JointPath)")
        if not (isinstance(move.dwell, (int, float)) and np.isfinite(move.dwell) and move.dwell >= 0):
            raise ServoarmError(f"move {i + 1}: dwell {move.dwell!r} s must be >= 0")
        blend = getattr(move, "blend", 0.0)
        if not (np.isfinite(blend) and (blend == 0 or blend >= 1e-6)):
            raise ServoarmError(f"move {i + 1}: blend radius {blend!r} m must be 0 or at least 1e-6 m")
        if run and not isinstance(move, Lin):
            raise ServoarmError(f"move {i}: a blend needs a LIN to follow, not a {type(move).__name__}")
        if isinstance(move, Lin) and (blend > 0 or run):
            if blend > 0 and move.dwell > 0:
                raise ServoarmError(f"move {i + 1}: a blended move cannot dwell")
            run.append(move)
            if blend == 0:
                speeds = [m.speed for m in run if m.speed is not None]
                out.append((i + 1 - len(run), _BlendedLins(tuple(run), min(speeds) if speeds else None, run[-1].dwell)))
                run = []
            continue
        out.append((i, move))
    if run:
        raise ServoarmError(f"move {len(moves)}: the last move cannot blend (it has no successor)")
    return out


@dataclass(frozen=True)
class _Segment:
    """One planned move: its profile over s, how s maps to poses or joints, and its end joints."""

    index: int
    profile: Profile
    t_start: float
    dwell: float
    q_start: np.ndarray
    path: Optional[_CartesianPath] = None  # Cartesian moves
    delta: Optional[np.ndarray] = None     # PTP: q = q_start + s * delta
    samples: Optional[JointPath] = None    # a JointPath: q interpolated at s / T_Ax (s in s)

    @property
    def t_end(self) -> float:
        return self.t_start + self.profile.duration


class _TrackingJump(ServoarmError):
    """The IK would jump between two samples: the move passes (near) a singularity too fast."""


MAX_SAMPLES = 5_000_000  # setpoints of one plan (5.5 hours at 4 ms)


def joint_jerk_limits(robot: Robot) -> np.ndarray:
    """The robot's joint jerk limits [rad/s^3], or, where its file has none, the acceleration
    limit reached in 50 ms."""
    return robot.jerk if robot.jerk is not None else robot.acceleration / 0.05


class Planner:
    """Plans a sequence of moves for one robot, sampled every T_Ax of its drives (4 ms if none).

    on_joint_limit: "slow" slows a Cartesian move down where it breaks a joint speed,
    acceleration or jerk limit (its profile warped in time), else, or where the IK cannot follow,
    the whole move (its profile limits scaled down); "refuse" raises an error that names the
    joint, the limit and the place on the path.
    """

    def __init__(self, robot: Robot, limits: CartesianLimits = CartesianLimits(), profile: str = "ruckig",
                 on_joint_limit: str = "slow"):
        if profile not in PROFILES:
            raise ServoarmError(f"profile {profile!r} is unknown; allowed: {', '.join(PROFILES)}")
        if on_joint_limit not in ("slow", "refuse"):
            raise ServoarmError(f"on_joint_limit {on_joint_limit!r} is unknown; allowed: slow, refuse")
        if not robot.analytic:
            raise ServoarmError(f"robot {robot.name}: planning needs the analytic IK ({robot.analytic_ik_reason})")
        for name in ("speed", "acceleration", "jerk", "orientation_speed"):
            value = getattr(limits, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ServoarmError(f"Cartesian limit {name} = {value!r} must be positive")
        self.robot, self.limits, self.profile, self.on_joint_limit = robot, limits, profile, on_joint_limit
        self.T = robot.dynamics.sample_times.position if robot.dynamics else 4e-3
        self.jerk = joint_jerk_limits(robot)
        # A joint step beyond four samples at full speed means the IK left the continuous branch.
        self.max_step = float(4 * np.max(robot.velocity) * self.T)

    def plan(self, moves: Sequence, start) -> Plan:
        """Plan `moves` from the DH joint vector `start` [rad]."""
        q_now = self.robot.checked_joints(start, "start", single=True)
        if not np.all(self.robot.within_limits(q_now)):
            raise ServoarmError(f"start joints {np.degrees(q_now).round(3).tolist()} deg are outside the joint limits")
        grouped = _group_blends(moves)
        samples, events, t0 = [], [], 0.0
        for number, (index, move) in enumerate(grouped):
            last = number == len(grouped) - 1
            slow = 1.0
            for attempt in range(8):
                segment = self._segment(index, move, t0, q_now, slow)
                # The grid points of this move and of its dwell (and, for the last, one at its end).
                end = segment.t_end + move.dwell
                k1 = np.ceil(end / self.T - 1e-9) if last else np.floor(end / self.T + 1e-9)
                k0 = np.ceil(t0 / self.T - 1e-9) + 0.0  # + 0.0: ceil(-1e-9) is -0.0, which files print as -0
                if k1 - k0 > MAX_SAMPLES:
                    raise ServoarmError(f"move {index + 1}: {k1 - k0:.3g} setpoints (more than {MAX_SAMPLES:.0e}); "
                                        "it lasts too long at this sample time")
                try:
                    piece = self._sample(segment, np.arange(k0, k1 + 1) * self.T)
                except _TrackingJump as exc:
                    if self.on_joint_limit == "refuse" or attempt == 7:
                        raise ServoarmError(str(exc)) from None
                    slow *= 2.0
                    continue
                # Given joint targets are held to the drives' limits, not to the planner's jerk.
                factor = self._joint_limit_factor(index, piece, exact_scaling=attempt == 0,
                                                  check_jerk=not isinstance(move, JointPath))
                if factor == 1.0:
                    break
                local = self._slow_where_needed(segment, piece, k0, k1 - k0, last) if slow == 1.0 else None
                if local is not None:
                    segment, piece = local
                    events.append(f"move {index + 1} slowed down where needed (up to {segment.profile.k.max():.3f} "
                                  "times) to keep the joint limits")
                    end = segment.t_end + move.dwell
                    break
                slow *= factor
            else:
                raise ServoarmError(f"move {index + 1}: slowing it down {slow:.3g} times did not keep the joint limits")
            if slow > 1.0:
                events.append(f"move {index + 1} slowed down {slow:.3f} times to keep the joint limits")
            samples.append(piece)
            q_now = self._end_joints(segment, piece)
            t0 = end
        return self._assemble(samples, events)

    def _segment(self, index, move, t0, q_start, slow) -> _Segment:
        if isinstance(move, JointPath):
            return self._joint_path_segment(index, move, t0, q_start, slow)
        if isinstance(move, Ptp):
            if (move.to is None) == (move.joints is None):
                raise ServoarmError(f"move {index + 1}: a Ptp needs either 'to' (a Pose) or 'joints'")
            q_end = (self.robot.checked_joints(move.joints, f"move {index + 1} joints", single=True)
                     if move.joints is not None else self._in_configuration(move.to, q_start, index))
            if not np.all(self.robot.within_limits(q_end)):
                raise ServoarmError(f"move {index + 1}: target joints {np.degrees(q_end).round(3).tolist()} deg are "
                                    "outside the joint limits")
            if not (isinstance(move.speed_factor, (int, float)) and 0 < move.speed_factor <= 1):
                raise ServoarmError(f"move {index + 1}: speed_factor {move.speed_factor!r} must lie in (0, 1]")
            delta = q_end - q_start
            span = np.abs(delta)
            moving = span > 1e-15
            f = move.speed_factor / slow
            if np.any(moving):  # s in [0, 1]: the tightest joint sets the limits of s, so all arrive together
                profile = make_profile(self.profile, 1.0, np.min(f * self.robot.velocity[moving] / span[moving]),
                                       np.min(f**2 * self.robot.acceleration[moving] / span[moving]),
                                       np.min(f**3 * self.jerk[moving] / span[moving]))
            else:
                profile = make_profile(self.profile, 0.0, 1.0, 1.0, 1.0)
            return _Segment(index, profile, t0, move.dwell, q_start, delta=delta)
        start = self.robot.fk(q_start)
        for target in ([m.to for m in move.lins] if isinstance(move, _BlendedLins) else
                       [move.to] if isinstance(move, (Lin, Circ)) else []):
            if not isinstance(target, Pose):
                raise ServoarmError(f"move {index + 1}: 'to' must be a Pose, not {type(target).__name__}")
            reach = self.robot.ik(target).reach
            if reach != "reachable":
                raise ServoarmError(f"move {index + 1}: the target {target.xyzabc('paper').round(6).tolist()} (paper "
                                    f"angle set) is out of reach ({reach})")
        speed = move.speed
        if speed is not None and not (isinstance(speed, (int, float)) and np.isfinite(speed) and speed > 0):
            raise ServoarmError(f"move {index + 1}: speed {speed!r} m/s must be positive")
        if isinstance(move, PathMove):
            poses = self.robot.checked_poses(move.poses)
            if move.times is not None:
                return _Segment(index, self._stamped_profile(index, poses, move.times, start, slow), t0, move.dwell,
                                q_start, path=_PolylinePath(poses))
            gap = start.distance(Pose.from_matrix(poses[0]))
            if gap[0] <= 1e-9:  # the path begins at the TCP: do not count its first pose twice
                poses = poses[1:]
            path = _PolylinePath(np.concatenate([start.matrix[None], poses]))
        elif isinstance(move, _BlendedLins):
            path = _BlendedPath(start, [m.to for m in move.lins], [m.blend for m in move.lins])
        elif isinstance(move, Lin):
            path = _LinPath(start, move.to)
        else:
            via = np.asarray(move.via, float)
            if via.shape != (3,) or not np.all(np.isfinite(via)):
                raise ServoarmError(f"move {index + 1}: the CIRC's via point must be 3 finite values [m]")
            path = _CircPath(start, via, move.to)
        v, a, j = path.parameter_limits(self.limits, speed)
        length = path.length if path.length > 1e-12 else path.angle
        return _Segment(index, make_profile(self.profile, length, v / slow, a / slow**2, j / slow**3), t0, move.dwell,
                        q_start, path=path)

    def _joint_path_segment(self, index, move: JointPath, t0, q_start, slow) -> _Segment:
        """Joint targets followed as given (s is the time into the move, stretched by `slow`)."""
        what = f"move {index + 1}"
        q = self.robot.checked_joints(move.joints, f"{what} joints")
        if q.ndim != 2 or len(q) < 2:
            raise ServoarmError(f"{what}: a JointPath needs at least 2 joint vectors, (N, 6)")
        reference = None
        if move.reference is not None:
            reference = self.robot.checked_joints(move.reference, f"{what} reference")
            if reference.shape != q.shape:
                raise ServoarmError(f"{what}: the reference has shape {reference.shape}, the joints {q.shape}")
        gap = np.abs(q[0] - q_start).max()
        if gap > 1e-9:
            raise ServoarmError(f"{what}: the joint targets start {np.degrees(gap):.3g} deg away from the current "
                                "joints; start the task there (start: joints) or move there first")
        outside = ~self.robot.within_limits(q)
        if np.any(outside):
            k = int(np.argmax(outside))
            raise ServoarmError(f"{what}: joint targets {np.degrees(q[k]).round(3).tolist()} deg at sample {k} are "
                                "outside the joint limits")
        length = (len(q) - 1) * self.T
        profile = Profile(length, np.array([length * slow]), np.zeros(1), np.zeros(1), np.array([1.0 / slow]),
                          np.zeros(1))
        return _Segment(index, profile, t0, move.dwell, q_start, samples=JointPath(q, reference, move.dwell))

    @staticmethod
    def _stamped_profile(index, poses: np.ndarray, times, start: Pose, slow: float) -> Profile:
        """A time-stamped path is followed as stamped (stretched by `slow`): constant speed between
        the stamps, its first stamp at the start of the move. It must begin at the current pose."""
        times = np.asarray(times, float)
        if times.shape != (len(poses),) or len(poses) < 2:
            raise ServoarmError(f"move {index + 1}: a time-stamped path needs at least 2 poses, each with a time")
        if not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise ServoarmError(f"move {index + 1}: the time stamps must be finite and increase")
        gap = start.distance(Pose.from_matrix(poses[0]))
        if gap[0] > 1e-6 or gap[1] > 1e-6:
            raise ServoarmError(f"move {index + 1}: the time-stamped path starts {gap[0]:.3g} m and {gap[1]:.3g} rad "
                                "away from the TCP; move there first (a LIN to its first pose)")
        path = _PolylinePath(poses)
        durations = np.diff(times) * slow
        return Profile(path.length, durations, np.zeros(len(durations)), path.s_points[:-1],
                       np.diff(path.s_points) / durations, np.zeros(len(durations)))

    def _in_configuration(self, pose: Pose, q_ref, index):
        """The IK of a PTP target in the configuration of q_ref (its ARM, ELBOW, FLIP), nearest."""
        if not isinstance(pose, Pose):
            raise ServoarmError(f"move {index + 1}: 'to' must be a Pose, not {type(pose).__name__}")
        flags = BRANCH_FLAGS[int(self.robot.branches_of(q_ref)[0][0])]
        result = self.robot.ik(pose, reference=q_ref)
        sol = result.select(*flags).nearest()
        if sol is None:
            raise ServoarmError(f"move {index + 1}: the target {pose.xyzabc('paper').round(6).tolist()} (paper angle "
                                f"set) has no IK solution in the configuration {tuple(int(x) for x in flags)} of the "
                                "start inside the joint limits")
        return sol.joints

    def _end_joints(self, segment: _Segment, piece: dict) -> np.ndarray:
        """The joints at the move's exact end, continuing from its last sample."""
        if segment.delta is not None:
            return segment.q_start + segment.delta
        if segment.samples is not None:
            return segment.samples.joints[-1]
        before = piece["q"][piece["t"] <= segment.t_end + 1e-12][-1]
        pose = segment.path.poses(np.array([segment.profile.length]))
        q, _, _, solved = self.robot.ik_track(np.ascontiguousarray(pose), before, self.max_step)
        return q[0] if solved else before

    def _sample(self, segment: _Segment, t: np.ndarray) -> dict:
        s, sd, sdd, sddd = segment.profile.sample(t - segment.t_start)
        if segment.samples is not None:
            return self._sample_joint_path(segment, t, s, sd, sdd)
        if segment.delta is not None:
            d = segment.delta
            q = segment.q_start + s[:, None] * d
            poses = self.robot.fk_batch(q)
            branch, status = self.robot.branches_of(q, poses)
            out = dict(q=q, qd=sd[:, None] * d, qdd=sdd[:, None] * d, qddd=sddd[:, None] * d, pose=poses,
                       branch=branch, status=status, cartesian=np.zeros(len(t), bool))
        else:
            poses = segment.path.poses(s)
            q, branch, status, solved = self.robot.ik_track(np.ascontiguousarray(poses), segment.q_start, self.max_step)
            if solved < len(poses):
                self._tracking_failure(segment, t[solved], s[solved], poses[solved],
                                       q[solved - 1] if solved else segment.q_start)
            qd, qdd, qddd = joint_derivatives(q, self.T)
            out = dict(q=q, qd=qd, qdd=qdd, qddd=qddd, pose=poses, branch=branch, status=status,
                       cartesian=np.ones(len(t), bool))
        out.update(t=t, s=s, s_dot=sd, s_ddot=sdd, move=np.full(len(t), segment.index))
        return out

    def _sample_joint_path(self, segment: _Segment, t, s, sd, sdd) -> dict:
        """A JointPath's targets at times t: linear between its samples (exact on its grid)."""
        given = segment.samples
        index = s / self.T
        grid = np.arange(len(given.joints))

        def at(x):
            return np.stack([np.interp(index, grid, x[:, j]) for j in range(6)], axis=1)

        q = at(given.joints)
        qd, qdd, qddd = joint_derivatives(q, self.T)
        poses = self.robot.fk_batch(q)
        branch, status = self.robot.branches_of(q, poses)
        out = dict(q=q, qd=qd, qdd=qdd, qddd=qddd, pose=poses, branch=branch, status=status,
                   cartesian=np.zeros(len(t), bool), t=t, s=s, s_dot=sd, s_ddot=sdd,
                   move=np.full(len(t), segment.index))
        if given.reference is not None:
            out["reference"] = at(given.reference)
        return out

    def _tracking_failure(self, segment: _Segment, t: float, s: float, pose: np.ndarray, q_prev: np.ndarray):
        """Raise why the IK could not follow the path at this sample."""
        where = f"move {segment.index + 1} at t = {t:.4f} s (s = {s:.6g})"
        shown = Pose.from_matrix(pose).xyzabc("paper").round(6).tolist()
        result = self.robot.ik(pose, reference=q_prev, include_unusable=True)
        if result.reach != "reachable":
            raise ServoarmError(f"{where}: the pose {shown} (paper angle set) is out of reach ({result.reach}): "
                                "the path leaves the workspace")
        continuous = min(result.solutions, key=lambda x: float(np.sum((x.joints - q_prev) ** 2)))
        if "out_of_limits" in continuous.flags:
            r = self.robot
            j = int(np.argmax((continuous.joints < r.lower - 1e-9) | (continuous.joints > r.upper + 1e-9)))
            raise ServoarmError(f"{where}: joint {r.joint_names[j]} would leave its range "
                                f"[{np.degrees(r.lower[j]):.3f}, {np.degrees(r.upper[j]):.3f}] deg (at "
                                f"{np.degrees(continuous.joints[j]):.3f} deg) to follow the path")
        nearest = result.nearest()
        if nearest is None:
            raise ServoarmError(f"{where}: the pose {shown} (paper angle set) has no IK solution inside the joint limits")
        jump = np.abs(nearest.joints - q_prev)
        j = int(np.argmax(jump))
        why = f" ({', '.join(nearest.flags)})" if nearest.flags else ""
        raise _TrackingJump(f"{where}: joint {self.robot.joint_names[j]} would jump by {np.degrees(jump[j]):.2f} deg in "
                            f"one sample to follow the path{why}; it passes (near) a singularity too fast")

    def _needed_slowing(self, piece: dict) -> np.ndarray:
        """Per sample, how many times slower the move must run there to keep the joint limits."""
        r = self.robot
        ratios = np.stack([np.abs(piece["qd"]) / r.velocity, np.sqrt(np.abs(piece["qdd"]) / r.acceleration),
                           np.cbrt(np.abs(piece["qddd"]) / self.jerk)])
        return np.maximum(ratios.max(axis=(0, 2)), 1.0)

    def _slow_where_needed(self, segment: _Segment, piece: dict, k0: float, count: float, last: bool):
        """A Cartesian move slowed down only where it breaks a joint limit: its profile warped in
        time by a smooth factor k(tau) >= the need at each sample (an envelope over 0.1 s). Returns
        (segment, piece), or None if a few rounds do not keep the limits (then the caller slows
        the whole move)."""
        from scipy.ndimage import maximum_filter1d, uniform_filter1d

        if segment.path is None or isinstance(segment.profile, WarpedProfile):
            return None
        base = segment.profile
        tau = np.clip(piece["t"] - segment.t_start, 0.0, base.duration)
        k = np.ones_like(tau)
        width = 2 * max(3, int(round(0.1 / self.T))) + 1
        warped = segment  # until the first round warps it
        for round_ in range(8):
            need = self._needed_slowing(piece)
            if need.max() <= 1.0 + 1e-6:
                return warped, piece
            # The need at real time t belongs to tau(t); carry it onto the tau grid. Later rounds
            # add a margin: the change of k itself adds a little acceleration.
            need_tau = np.interp(tau, piece["tau"], need) if "tau" in piece else need
            margin = 1.001 if round_ == 0 else 1.01
            envelope = maximum_filter1d(k * np.where(need_tau > 1.0, need_tau * margin, 1.0), size=width,
                                        mode="nearest")
            k = np.maximum(uniform_filter1d(envelope, size=width, mode="nearest"), 1.0)
            warped_profile = WarpedProfile(base, tau, k)
            warped = _Segment(segment.index, warped_profile, segment.t_start, segment.dwell, segment.q_start,
                              path=segment.path)
            end = warped.t_end + segment.dwell
            k1 = np.ceil(end / self.T - 1e-9) if last else np.floor(end / self.T + 1e-9)
            if k1 - k0 > MAX_SAMPLES:
                return None
            try:
                piece = self._sample(warped, np.arange(k0, k1 + 1) * self.T)
            except _TrackingJump:
                return None
            times = warped_profile._t
            piece["tau"] = np.interp(piece["t"] - segment.t_start, times, tau)
        return None

    def _joint_limit_factor(self, index: int, piece: dict, exact_scaling: bool = True, check_jerk: bool = True) -> float:
        """How many times the move must be slowed down (1: not at all); with "refuse" an error.

        Slowing a smooth move down by f divides its speeds by f, accelerations by f^2 and jerks
        by f^3 (exact_scaling). At a corner of a path the sampled acceleration and jerk fall only
        with 1/f, so later attempts take the ratios as they are. check_jerk: also the jerk limits."""
        r = self.robot
        ratios = [np.abs(piece["qd"]) / r.velocity, np.abs(piece["qdd"]) / r.acceleration,
                  np.abs(piece["qddd"]) / self.jerk * check_jerk]
        if exact_scaling:
            ratios = [ratios[0], np.sqrt(ratios[1]), np.cbrt(ratios[2])]
        worst = [float(x.max(initial=0.0)) for x in ratios]
        if max(worst) <= 1.0 + 1e-6:  # what sampling the slowed profile anew can leave
            return 1.0
        if self.on_joint_limit == "refuse":
            kind = int(np.argmax(worst))
            k, j = np.unravel_index(np.argmax(ratios[kind]), ratios[kind].shape)
            value = np.abs((piece["qd"], piece["qdd"], piece["qddd"])[kind][k, j])
            limit = (r.velocity, r.acceleration, self.jerk)[kind][j]
            unit = ("rad/s", "rad/s^2", "rad/s^3")[kind]
            raise ServoarmError(f"move {index + 1} at t = {piece['t'][k]:.4f} s (s = {piece['s'][k]:.6g}): joint "
                                f"{r.joint_names[j]} {('speed', 'acceleration', 'jerk')[kind]} {value:.4g} {unit} "
                                f"exceeds its limit {limit:.4g} {unit}")
        # A little more: the slowed move's peaks fall between other samples.
        return max(worst) * (1 + 1e-3)

    def _assemble(self, samples: list[dict], events: list[str]) -> Plan:
        for piece in samples:
            piece.pop("tau", None)
        given = [piece.pop("reference", None) for piece in samples]
        data = {k: np.concatenate([p[k] for p in samples]) for k in samples[0]}
        cartesian = data.pop("cartesian")
        reference = (None if all(r is None for r in given) else
                     np.concatenate([p["q"] if r is None else r for p, r in zip(samples, given)]))
        plan = Plan(**data, events=events, reference=reference)
        # A singularity passed: sin(theta5 + offset5) or the elbow's measure changes sign between
        # samples of a Cartesian move, or a sample lies on it.
        theta5 = plan.q[:, 4] + self.robot.dh[4, 3]
        crossing = np.flatnonzero(np.diff(np.sign(np.sin(theta5))) != 0)
        near = np.flatnonzero(plan.status & 1)
        for k in sorted(set(crossing[cartesian[crossing]].tolist()) | set(near[cartesian[near]].tolist())):
            plan.events.append(f"wrist singularity (theta5 = 0) passed at t = {plan.t[k]:.4f} s in move {plan.move[k] + 1}")
        for name, bit in (("shoulder", 2), ("elbow", 4)):
            hit = np.flatnonzero((plan.status & bit) & cartesian)
            if len(hit):
                plan.events.append(f"{name} singularity on the path: {len(hit)} samples from t = "
                                   f"{plan.t[hit[0]]:.4f} s in move {plan.move[hit[0]] + 1}")
        for k in np.flatnonzero(np.diff(plan.branch.astype(int)) != 0):
            before, after = BRANCH_FLAGS[plan.branch[k]], BRANCH_FLAGS[plan.branch[k + 1]]
            plan.events.append(f"configuration change at t = {plan.t[k + 1]:.4f} s in move {plan.move[k + 1] + 1}: "
                               f"(ARM, ELBOW, FLIP) {tuple(int(x) for x in before)} -> {tuple(int(x) for x in after)}")
        return plan


def plot_joint_kinematics(plan: Plan, robot: Robot, title: str = ""):
    """A matplotlib Figure: joint angles, speeds, accelerations and jerks over time, with the
    limits dashed (degrees, labelled)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    deg = 180 / np.pi
    jerk = joint_jerk_limits(robot)
    rows = (("angle [deg]", plan.q, None), ("speed [deg/s]", plan.qd, robot.velocity),
            ("acceleration [deg/s^2]", plan.qdd, robot.acceleration), ("jerk [deg/s^3]", plan.qddd, jerk))
    fig, axes = plt.subplots(len(rows), 1, figsize=(11, 11), sharex=True)
    for ax, (label, values, limit) in zip(axes, rows):
        for j in range(6):
            line, = ax.plot(plan.t, values[:, j] * deg, lw=1, label=robot.joint_names[j])
            if limit is not None and np.abs(values[:, j]).max() > 0.5 * limit[j]:
                ax.axhline(limit[j] * deg, ls="--", lw=0.7, color=line.get_color())
                ax.axhline(-limit[j] * deg, ls="--", lw=0.7, color=line.get_color())
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(ncol=6, fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title + "  (dashed: joint limits near which an axis comes)")
    fig.tight_layout()
    return fig
