"""The geometry of Cartesian moves: positions and rotations as functions of the path
parameter s in [0, length] (arc length [m], or the rotation angle [rad] of a pure
reorientation), for LIN, CIRC, blended LINs and polylines of poses.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from ..io.errors import ServoarmError
from ..io.signals import interpolate_columns
from ..kinematics.poses import Pose, RotationSlerp, rotation_angle
from .moves import CartesianLimits


def _slerp(r0: np.ndarray, r1: np.ndarray, fraction: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) a fraction (N,) of the way from r0 to r1 (3, 3) (clipped to [0, 1])."""
    return RotationSlerp([0.0, 1.0], np.stack([r0, r1]))(np.clip(fraction, 0, 1))


def _transforms(positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    t = np.zeros((len(positions), 4, 4))
    t[:, :3, :3], t[:, :3, 3], t[:, 3, 3] = rotations, positions, 1.0
    return t


class CartesianPath:
    """Positions and rotations as functions of s in [0, length]."""

    length: float
    angle: float  # total rotation [rad]; subclasses define poses(s) -> (N, 4, 4)
    angle_rate: float = 0.0  # the largest rotation per length on the path [rad/m]
    curvature: float = 0.0  # the largest curvature of the path [1/m]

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


class LinPath(CartesianPath):
    def __init__(self, start: Pose, end: Pose):
        self.p0, self.p1, self.r0, self.r1 = start.position, end.position, start.rotation, end.rotation
        self.length = float(np.linalg.norm(self.p1 - self.p0))
        self.angle = float(rotation_angle(self.r0, self.r1))
        self.angle_rate = self.angle / self.length if self.length > 1e-12 else 0.0

    def poses(self, s):
        total = self.length if self.length > 1e-12 else self.angle
        f = np.clip(s / total, 0, 1) if total > 0 else np.ones_like(s)
        return _transforms(self.p0 + f[:, None] * (self.p1 - self.p0), _slerp(self.r0, self.r1, f))


class CircPath(CartesianPath):
    def __init__(self, start: Pose, via: np.ndarray, end: Pose):
        a, b, c = start.position, np.asarray(via, float), end.position
        ab, ac = b - a, c - a
        n = np.cross(ab, ac)
        if np.linalg.norm(n) < 1e-9 * max(np.linalg.norm(ab), np.linalg.norm(ac), 1e-9) ** 2:
            raise ServoarmError(
                f"CIRC: start {a.tolist()}, via {b.tolist()} and end {c.tolist()} lie on a line; the arc is undefined"
            )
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


class BlendedPath(CartesianPath):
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
                    raise ServoarmError(
                        f"LIN {i}: the path turns back by {turn:.2f} deg at its end: a blend cannot "
                        f"round a turn of more than {MAX_BLENDED_TURN:g} deg (its curve would stop "
                        "there); give this move blend: 0"
                    )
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
                pos[inside] = ((1 - u) ** 2)[:, None] * p0 + (2 * u * (1 - u))[:, None] * p1 + (u**2)[:, None] * p2
                rot[inside] = _slerp(data[3], data[4], local / length)
        return _transforms(pos, rot)


class PolylinePath(CartesianPath):
    def __init__(self, poses: np.ndarray):
        self.positions = poses[:, :3, 3]
        steps = np.linalg.norm(np.diff(self.positions, axis=0), axis=1)
        if np.any(steps <= 1e-12):
            raise ServoarmError("path: two successive poses at the same position; each step must move the TCP")
        self.s_points = np.concatenate([[0.0], np.cumsum(steps)])
        self.length = float(self.s_points[-1])
        self.slerp = RotationSlerp(self.s_points, poses[:, :3, :3])
        self.angle_rate = float(np.max(self.slerp.step_angles / steps))  # rad per m, the largest
        self.angle = self.angle_rate * self.length

    def poses(self, s):
        s = np.clip(s, 0, self.length)
        p = interpolate_columns(s, self.s_points, self.positions)
        return _transforms(p, self.slerp(s))
