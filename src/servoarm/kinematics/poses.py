"""Poses: position [m] plus rotation, and the angle sets users meet.

Every function that takes or gives three angles names its angle set; none is implied:

- ``paper``: the paper's (A, B, C) with R = Rz(C) Ry(B) Rx(A)
- ``kuka``: KUKA's (A, B, C) with R = Rz(A) Ry(B) Rx(C)
- ``zyz``: Euler angles (a, b, c) with R = Rz(a) Ry(b) Rz(c)

Angles are radians. At gimbal lock (B = +-pi/2 for ``paper`` and ``kuka``, b = 0 or pi for
``zyz``) only a sum or difference of two angles is defined; the angle applied first (the
rightmost factor: A for ``paper``, C for ``kuka``, c for ``zyz``) is then set to 0. This is why
the paper writes P2 as [0, 1.3975, 1.346, 0, pi/2, pi/2].

Quaternions are (w, x, y, z), with w >= 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .. import _core
from ..io.errors import ServoarmError, shown

AngleSet = Literal["paper", "kuka", "zyz"]
ANGLE_SETS: tuple[str, ...] = ("paper", "kuka", "zyz")

# The intrinsic sequence (scipy's name) of each set, and whether the set's values are in reverse order.
_SCIPY_SEQUENCE = {"paper": ("ZYX", True), "kuka": ("ZYX", False), "zyz": ("ZYZ", False)}

ORTHONORMAL_TOLERANCE = 1e-6
# Below this |cos| (|sin| for zyz) of the middle angle the inner angle is set to 0 (see the
# module docstring); the round trip then stays within 1e-12 rad times |inner angle|.
GIMBAL_LOCK_TOLERANCE = 1e-12


def _sequence(angle_set: str) -> tuple[str, bool]:
    try:
        return _SCIPY_SEQUENCE[angle_set]
    except (KeyError, TypeError):
        raise ServoarmError(f"angle set {angle_set!r} is unknown; allowed: {', '.join(ANGLE_SETS)}") from None


_FLOAT64 = np.dtype(np.float64)


def real_array_or_none(values) -> np.ndarray | None:
    """`values` as a float64 array if numpy makes an array of real numbers of it (booleans,
    integers, floats, or objects that convert to float), else None: strings, complex numbers,
    dates, ragged or too large values are no angles or lengths, and converting them would drop
    or invent a part."""
    try:
        arr = np.asarray(values)
        if arr.dtype is _FLOAT64:  # most lists of numbers: no second look
            return arr
        return arr.astype(_FLOAT64, copy=False) if arr.dtype.kind in "biufO" else None
    except (TypeError, ValueError, ArithmeticError):  # ArithmeticError: OverflowError and the like
        return None


def as_plain_float64(values):
    """`values` as a float64 array, as the single calls of _core take them (values itself if it
    is one), or unchanged if it holds no real numbers (the Python checks then say why)."""
    arr = real_array_or_none(values)
    return values if arr is None else arr


def _finite(values, name: str, last_shape: tuple[int, ...]) -> np.ndarray:
    arr = real_array_or_none(values)
    if arr is None:
        raise ServoarmError(f"{name}: {shown(values)} is not an array of numbers")
    if arr.shape[arr.ndim - len(last_shape) :] != last_shape or arr.ndim < len(last_shape):
        raise ServoarmError(f"{name}: shape {arr.shape} is not (..., {', '.join(map(str, last_shape))})")
    if not np.all(np.isfinite(arr)):
        raise ServoarmError(f"{name}: has a non-finite value (NaN or Inf)")
    return arr


_EYE3 = np.eye(3)


def check_rotation(rotation, name: str = "rotation") -> np.ndarray:
    """Return `rotation` (..., 3, 3) as an array after checking it is a proper rotation."""
    r = _finite(rotation, name, (3, 3))
    largest = float(np.abs(r).max(initial=0.0))
    if largest > 1.0 + ORTHONORMAL_TOLERANCE:  # no rotation (and its square could overflow)
        raise ServoarmError(
            f"{name}: not a rotation matrix (an entry of magnitude {largest:.7g}; a rotation's are at most 1)"
        )
    err = _orthonormality_error(r)
    if err > ORTHONORMAL_TOLERANCE or np.any(_determinants(r) <= 0):
        raise ServoarmError(
            f"{name}: not a rotation matrix (orthonormality error {err:.2e}, "
            f"allowed {ORTHONORMAL_TOLERANCE:g}, determinant must be +1)"
        )
    return r


_FEW_MATRICES = 64  # up to here numpy's matmul and det are quicker (per call) than the column arithmetic


def _orthonormality_error(r: np.ndarray) -> float:
    """max |R^T R - I| over matrices (..., 3, 3). For many matrices, the six distinct entries of
    R^T R as sums of column products: four times faster than a batched matmul of 3x3 matrices."""
    if r.size <= 9 * _FEW_MATRICES:
        return float(np.abs(np.swapaxes(r, -1, -2) @ r - _EYE3).max(initial=0.0))
    c = [r[..., :, j] for j in range(3)]
    err = 0.0
    for i in range(3):
        for j in range(i, 3):
            entry = c[i][..., 0] * c[j][..., 0] + c[i][..., 1] * c[j][..., 1] + c[i][..., 2] * c[j][..., 2]
            err = max(err, float(np.abs(entry - (i == j)).max(initial=0.0)))
    return err


def _determinants(r: np.ndarray) -> np.ndarray:
    """Determinants (...) of matrices (..., 3, 3); for many, by the rule of Sarrus (np.linalg.det
    calls LAPACK once per matrix)."""
    if r.size <= 9 * _FEW_MATRICES:
        return np.linalg.det(r)
    return (
        r[..., 0, 0] * (r[..., 1, 1] * r[..., 2, 2] - r[..., 1, 2] * r[..., 2, 1])
        - r[..., 0, 1] * (r[..., 1, 0] * r[..., 2, 2] - r[..., 1, 2] * r[..., 2, 0])
        + r[..., 0, 2] * (r[..., 1, 0] * r[..., 2, 1] - r[..., 1, 1] * r[..., 2, 0])
    )


def rotation_from_angles(angles, angle_set: AngleSet) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from angles (..., 3) [rad] of the named set."""
    seq, reverse = _sequence(angle_set)
    a = _finite(angles, "angles", (3,))
    values = (a[..., ::-1] if reverse else a).reshape(-1, 3)
    return _matrices_from_quaternions(_quaternions_from_euler(seq, values)).reshape(a.shape[:-1] + (3, 3))


def _quaternions_from_euler(seq: str, angles: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) as (x, y, z, w) of intrinsic rotations `seq` (e.g. "ZYX") by angles
    (N, 3) [rad]: the product of the three elementary ones. The same operations in the same
    order as scipy's Rotation.from_euler, so the same bits (tests/test_poses.py), without
    importing scipy.spatial (about 0.3 s, most of a short command's time)."""
    result = None
    for k, axis in enumerate(seq):
        q = np.zeros((len(angles), 4))
        half = angles[:, k] / 2
        q[:, "XYZ".index(axis)] = np.sin(half)
        q[:, 3] = np.cos(half)
        result = q if result is None else _quaternion_product(result, q)
    return result


def _quaternion_product(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The products p q (N, 4) of quaternions p and q (N, 4) or (1, 4) as (x, y, z, w): the
    rotation q followed by p, in the operations of scipy's composition (not normalised)."""
    out = np.empty(np.broadcast_shapes(p.shape, q.shape))
    out[:, 3] = p[:, 3] * q[:, 3] - p[:, 0] * q[:, 0] - p[:, 1] * q[:, 1] - p[:, 2] * q[:, 2]
    cross = (
        p[:, 1] * q[:, 2] - p[:, 2] * q[:, 1],
        p[:, 2] * q[:, 0] - p[:, 0] * q[:, 2],
        p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0],
    )
    for i in range(3):
        out[:, i] = p[:, 3] * q[:, i] + q[:, 3] * p[:, i] + cross[i]
    return out


def _normalized(xyzw: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) divided by their lengths (the squares summed in scipy's order, x, y, z, w)."""
    x, y, z, w = xyzw.T
    return xyzw / np.sqrt(x * x + y * y + z * z + w * w)[:, None]


def _canonical(xyzw: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) as (x, y, z, w) turned to scipy's canonical sign (of q and -q, the one
    whose first non-zero entry of w, x, y, z is positive)."""
    x, y, z, w = xyzw.T
    flip = (w < 0) | ((w == 0) & ((x < 0) | ((x == 0) & ((y < 0) | ((y == 0) & (z < 0))))))
    return np.where(flip[:, None], -xyzw, xyzw)


def _orthogonalized(matrices: np.ndarray) -> np.ndarray:
    """Matrices (N, 3, 3) as scipy's Rotation.from_matrix takes them: those whose Gram matrix
    is not the identity (np.isclose with atol 1e-12) replaced by the nearest orthogonal one,
    U V^T of their SVD; the others as they are."""
    gram = matrices @ np.swapaxes(matrices, 1, 2)
    bad = ~np.all(np.isclose(gram, _EYE3, atol=1e-12), axis=(1, 2))
    if not np.any(bad):
        return matrices
    fixed = matrices.copy()
    u, _, vt = np.linalg.svd(matrices[bad])
    fixed[bad] = u @ vt
    return fixed


def _quaternions_from_matrices(matrices: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) as (x, y, z, w) of rotation matrices (N, 3, 3) (determinant > 0),
    by scipy's Rotation.from_matrix (its orthogonalisation, then the largest of the diagonal
    and the trace picks the formula), in its operations and with its signs (not canonical)."""
    m = _orthogonalized(matrices)
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    choice = np.argmax(np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2], trace], axis=1), axis=1)
    q = np.empty((len(m), 4))
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        rows = choice == i
        n = m[rows]
        q[rows, i] = 1 - trace[rows] + 2 * n[:, i, i]
        q[rows, j] = n[:, j, i] + n[:, i, j]
        q[rows, k] = n[:, k, i] + n[:, i, k]
        q[rows, 3] = n[:, k, j] - n[:, j, k]
    rows = choice == 3
    n = m[rows]
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        q[rows, i] = n[:, k, j] - n[:, j, k]
    q[rows, 3] = 1 + trace[rows]
    return _normalized(q)


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """atan2 (N,) [rad] of arrays (N,) by the C library, as scipy's Cython calls it: numpy's
    own np.arctan2 is a SIMD approximation on AVX-512 processors that differs from it in the
    last bit now and then. Used on key rotations only (a path's poses, not every sample), where
    a Python loop over them costs little beside the rest of the planning."""
    return np.fromiter(map(math.atan2, y.tolist(), x.tolist()), float, len(y))


def _quaternion_angles(xyzw: np.ndarray) -> np.ndarray:
    """Rotation angles (N,) [rad] in [0, pi] of unit quaternions (N, 4) as (x, y, z, w), as
    scipy's Rotation.magnitude."""
    x, y, z, w = xyzw.T
    return 2 * _atan2(np.sqrt(x * x + y * y + z * z), np.abs(w))


def _rotation_vectors(xyzw: np.ndarray) -> np.ndarray:
    """Rotation vectors (N, 3) [rad] (axis times angle, angle in [0, pi]) of unit quaternions
    (N, 4) as (x, y, z, w), as scipy's Rotation.as_rotvec (a series below 1e-3 rad)."""
    q = _canonical(xyzw)
    x, y, z, w = q.T
    angle = 2 * _atan2(np.sqrt(x * x + y * y + z * z), w)
    small = angle <= 1e-3
    angle2 = angle * angle
    with np.errstate(divide="ignore", invalid="ignore"):  # 0 / sin(0): the series is taken there
        scale = np.where(small, 2 + angle2 / 12 + 7 * angle2 * angle2 / 2880, angle / np.sin(angle / 2))
    return scale[:, None] * q[:, :3]


def _quaternions_from_rotation_vectors(vectors: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) as (x, y, z, w) of rotation vectors (N, 3) [rad], as scipy's
    Rotation.from_rotvec (a series below 1e-3 rad)."""
    x, y, z = vectors.T
    angle = np.sqrt(x * x + y * y + z * z)
    angle2 = angle * angle
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(angle <= 1e-3, 0.5 - angle2 / 48 + angle2 * angle2 / 3840, np.sin(angle / 2) / angle)
    q = np.empty((len(vectors), 4))
    q[:, :3] = scale[:, None] * vectors
    q[:, 3] = np.cos(angle / 2)
    return q


def _matrices_from_quaternions(xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) as (x, y, z, w), as scipy's as_matrix."""
    x, y, z, w = xyzw.T
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    m = np.empty((len(xyzw), 3, 3))
    m[:, 0, 0] = x2 - y2 - z2 + w2
    m[:, 1, 0] = 2 * (xy + zw)
    m[:, 2, 0] = 2 * (xz - yw)
    m[:, 0, 1] = 2 * (xy - zw)
    m[:, 1, 1] = -x2 + y2 - z2 + w2
    m[:, 2, 1] = 2 * (yz + xw)
    m[:, 0, 2] = 2 * (xz + yw)
    m[:, 1, 2] = 2 * (yz - xw)
    m[:, 2, 2] = -x2 - y2 + z2 + w2
    return m


def _rot_z(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    r = np.zeros(angle.shape + (3, 3))
    r[..., 0, 0], r[..., 0, 1], r[..., 1, 0], r[..., 1, 1], r[..., 2, 2] = c, -s, s, c, 1.0
    return r


def angles_from_rotation(rotation, angle_set: AngleSet) -> np.ndarray:
    """Angles (..., 3) [rad] of the named set from rotation matrices (..., 3, 3).

    The outer angle (about z, applied last) is taken first; the other two come from
    Rz(outer)^T R, whose entries are well conditioned, so the angles always give back the
    matrix to rounding, also next to gimbal lock where only their sum or difference matters.
    """
    seq, reverse = _sequence(angle_set)
    r = check_rotation(rotation)
    if seq == "ZYX":  # R = Rz(outer) Ry(mid) Rx(inner)
        x, y = r[..., 0, 0], r[..., 1, 0]
        locked_x, locked_y = r[..., 1, 1], -r[..., 0, 1]  # Rz(outer) Ry(+-pi/2): inner = 0
    else:  # ZYZ: R = Rz(outer) Ry(mid) Rz(inner)
        x, y = r[..., 0, 2], r[..., 1, 2]
        locked_x, locked_y = r[..., 1, 1], -r[..., 0, 1]  # Rz(outer) Ry(0 or pi): inner = 0
    locked = np.hypot(x, y) < GIMBAL_LOCK_TOLERANCE
    outer = np.where(locked, np.arctan2(locked_y, locked_x), np.arctan2(y, x))
    rest = np.swapaxes(_rot_z(outer), -1, -2) @ r
    if seq == "ZYX":  # rest = Ry(mid) Rx(inner)
        mid = np.arctan2(-rest[..., 2, 0], rest[..., 0, 0])
        inner = np.arctan2(-rest[..., 1, 2], rest[..., 1, 1])
    else:  # rest = Ry(mid) Rz(inner)
        mid = np.arctan2(rest[..., 0, 2], rest[..., 2, 2])
        inner = np.arctan2(rest[..., 1, 0], rest[..., 1, 1])
    values = np.stack([outer, mid, inner], axis=-1)
    # Named order: paper (A, B, C) = (inner, mid, outer); kuka (A, B, C) and zyz = (outer, mid, inner).
    return values[..., ::-1] if reverse else values


def quaternion_from_rotation(rotation) -> np.ndarray:
    """Unit quaternions (..., 4) as (w, x, y, z) with w >= 0 (scipy's canonical form) of
    rotation matrices (..., 3, 3)."""
    r = check_rotation(rotation)
    xyzw = _canonical(_quaternions_from_matrices(r.reshape(-1, 3, 3)))
    return np.roll(xyzw, 1, axis=-1).reshape(r.shape[:-2] + (4,))


def rotation_from_quaternion(quaternion) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4) given as (w, x, y, z)."""
    q = _finite(quaternion, "quaternion", (4,))
    norm = np.linalg.norm(q, axis=-1)
    if np.any(norm < 1e-12):
        raise ServoarmError("quaternion: has zero length")
    xyzw = np.roll(q.reshape(-1, 4), -1, axis=-1)
    return _matrices_from_quaternions(_normalized(xyzw)).reshape(q.shape[:-1] + (3, 3))


class RotationSlerp:
    """Spherical linear interpolation between key rotations at key times, as scipy's Slerp
    (the same operations, so its results to rounding; tests/test_slerp.py), without importing
    scipy.spatial: between keys i and i+1 the rotation R_i exp(alpha log(R_i^T R_(i+1))),
    alpha the fraction of the way from t_i to t_(i+1), a turn about one axis at a constant rate
    by the shorter way (the relative rotation's angle in [0, pi]).

    Parameters
    ----------
    times : array_like (K,)
        The key times (any unit, e.g. s or a path length [m]), strictly increasing, K >= 2.
    rotations : array_like (K, 3, 3)
        The key rotation matrices (proper rotations).

    Attributes
    ----------
    step_angles : numpy.ndarray (K - 1,)
        The angle [rad] of each step's relative rotation R_i^T R_(i+1), in [0, pi].
    """

    def __init__(self, times, rotations):
        self.times = np.asarray(times, dtype=float)
        if self.times.ndim != 1 or len(self.times) < 2 or not np.all(np.diff(self.times) > 0):  # NaN too
            raise ServoarmError(f"SLERP: key times {self.times.tolist()} must be at least 2 and strictly increasing")
        q = _quaternions_from_matrices(check_rotation(rotations, "SLERP key rotations").reshape(-1, 3, 3))
        if len(q) != len(self.times):
            raise ServoarmError(f"SLERP: {len(q)} key rotations for {len(self.times)} key times")
        self._starts, self._durations = q[:-1], np.diff(self.times)
        inverse = q[:-1] * [-1.0, -1.0, -1.0, 1.0]  # of a unit quaternion: its conjugate
        relative = _normalized(_quaternion_product(inverse, q[1:]))
        self.step_angles = _quaternion_angles(relative)
        self._steps = _rotation_vectors(relative)

    def __call__(self, times) -> np.ndarray:
        """The interpolated rotations.

        Parameters
        ----------
        times : array_like (N,)
            Where to interpolate, within [times[0], times[-1]] (both included).

        Returns
        -------
        numpy.ndarray (N, 3, 3)
            The rotation matrices.
        """
        t = np.atleast_1d(np.asarray(times, dtype=float))
        outside = t[~((t >= self.times[0]) & (t <= self.times[-1]))]  # NaN too
        if len(outside):
            raise ServoarmError(
                f"SLERP: time {outside[0]:g} is outside the key times [{self.times[0]:g}, {self.times[-1]:g}]"
            )
        index = np.searchsorted(self.times, t) - 1
        index[t == self.times[0]] = 0
        alpha = (t - self.times[index]) / self._durations[index]
        turn = _quaternions_from_rotation_vectors(self._steps[index] * alpha[:, None])
        return _matrices_from_quaternions(_normalized(_quaternion_product(self._starts[index], turn)))


def rotation_angle(r_a, r_b) -> np.ndarray:
    """Angle [rad] of the rotation r_a^T r_b: how far orientation b is from a. Shapes (..., 3, 3)."""
    rel = np.swapaxes(np.asarray(r_a, float), -1, -2) @ np.asarray(r_b, float)
    # atan2 of |axis part| and trace part is accurate for small and large angles alike.
    axis = np.stack(
        [rel[..., 2, 1] - rel[..., 1, 2], rel[..., 0, 2] - rel[..., 2, 0], rel[..., 1, 0] - rel[..., 0, 1]], axis=-1
    )
    return np.arctan2(np.linalg.norm(axis, axis=-1), np.trace(rel, axis1=-2, axis2=-1) - 1.0)


def matrices_from_xyzabc(values, angle_set: AngleSet) -> np.ndarray:
    """Homogeneous transforms (..., 4, 4) from rows [x, y, z (m), three angles (rad)]."""
    v = _finite(values, "pose", (6,))
    t = np.zeros(v.shape[:-1] + (4, 4))
    t[..., :3, :3] = rotation_from_angles(v[..., 3:], angle_set)
    t[..., :3, 3] = v[..., :3]
    t[..., 3, 3] = 1.0
    return t


def xyzabc_from_matrices(transforms, angle_set: AngleSet) -> np.ndarray:
    """Rows [x, y, z (m), three angles (rad)] from homogeneous transforms (..., 4, 4)."""
    t = _finite(transforms, "transform", (4, 4))
    return np.concatenate([t[..., :3, 3], angles_from_rotation(t[..., :3, :3], angle_set)], axis=-1)


@dataclass(frozen=True)
class Pose:
    """A frame in space: position [m] and rotation matrix, both in the parent (world) frame.

    Parameters
    ----------
    position : array_like (3,)
        The frame's origin [m].
    rotation : array_like (3, 3)
        The rotation matrix whose columns are the frame's axes; it must be orthonormal within
        ORTHONORMAL_TOLERANCE with determinant +1.

    Raises
    ------
    servoarm.io.errors.ServoarmError
        A value is not finite, a shape is wrong, or `rotation` is no rotation matrix.
    """

    position: np.ndarray
    rotation: np.ndarray

    def __post_init__(self):
        # Float64 arrays of shapes (3,) and (3, 3) that pass the checks are kept as given (one
        # call into C++); other array_likes (lists, other dtypes) are converted and checked in
        # C++ the same way; what still fails is checked here, and refused with the reason.
        if _core.pose_parts_are_proper(self.position, self.rotation, ORTHONORMAL_TOLERANCE):
            return
        position, rotation = as_plain_float64(self.position), as_plain_float64(self.rotation)
        if not _core.pose_parts_are_proper(position, rotation, ORTHONORMAL_TOLERANCE):
            position = _finite(self.position, "position", (3,)).reshape(3)
            rotation = check_rotation(self.rotation).reshape(3, 3)
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "rotation", rotation)

    @classmethod
    def _unchecked(cls, position: np.ndarray, rotation: np.ndarray) -> Pose:
        """A Pose of a position (3,) and a rotation (3, 3) known to be proper (computed ones, as
        FK's), without the checks."""
        pose = object.__new__(cls)
        object.__setattr__(pose, "position", position)
        object.__setattr__(pose, "rotation", rotation)
        return pose

    @classmethod
    def from_xyzabc(cls, values, angle_set: AngleSet) -> Pose:
        """The pose of a position and three angles.

        Parameters
        ----------
        values : array_like (6,)
            [x, y, z] [m], then the three angles [rad] of `angle_set`, in that set's order.
        angle_set : {"paper", "kuka", "zyz"}
            The angle set (see the module docstring): "paper" (A, B, C) with
            R = Rz(C) Ry(B) Rx(A), "kuka" (A, B, C) with R = Rz(A) Ry(B) Rx(C), "zyz" (a, b, c)
            with R = Rz(a) Ry(b) Rz(c).

        Returns
        -------
        Pose
        """
        v = _finite(values, "pose", (6,))
        if v.shape != (6,):
            raise ServoarmError(f"pose: shape {v.shape} is not (6,): [x, y, z, three angles] expected")
        t = matrices_from_xyzabc(v, angle_set)
        return cls(t[:3, 3], t[:3, :3])

    @classmethod
    def from_matrix(cls, transform) -> Pose:
        """The pose of a homogeneous transform.

        Parameters
        ----------
        transform : array_like (4, 4)
            Rotation in the upper left (3, 3), position [m] in the last column; the last row
            must be [0, 0, 0, 1].

        Returns
        -------
        Pose
        """
        t = _finite(transform, "transform", (4, 4))
        if not np.allclose(t[3], [0.0, 0.0, 0.0, 1.0]):
            raise ServoarmError(f"transform: last row {t[3].tolist()} must be [0, 0, 0, 1]")
        return cls(t[:3, 3], t[:3, :3])

    @classmethod
    def from_quaternion(cls, position, quaternion_wxyz) -> Pose:
        """The pose of a position and a quaternion.

        Parameters
        ----------
        position : array_like (3,)
            The origin [m].
        quaternion_wxyz : array_like (4,)
            The rotation as (w, x, y, z), scalar first; any non-zero length (it is normalised).

        Returns
        -------
        Pose
        """
        return cls(position, rotation_from_quaternion(quaternion_wxyz))

    @property
    def matrix(self) -> np.ndarray:
        """The homogeneous transform.

        Returns
        -------
        numpy.ndarray (4, 4)
            Rotation in the upper left (3, 3), position [m] in the last column, last row
            [0, 0, 0, 1] (a new array on every call).
        """
        t = np.eye(4)
        t[:3, :3] = self.rotation
        t[:3, 3] = self.position
        return t

    def angles(self, angle_set: AngleSet) -> np.ndarray:
        """The rotation as three angles of the named set.

        Parameters
        ----------
        angle_set : {"paper", "kuka", "zyz"}
            "paper" (A, B, C) with R = Rz(C) Ry(B) Rx(A), "kuka" (A, B, C) with
            R = Rz(A) Ry(B) Rx(C), "zyz" (a, b, c) with R = Rz(a) Ry(b) Rz(c).

        Returns
        -------
        numpy.ndarray (3,)
            The angles [rad] in the set's order, each in [-pi, pi] (the middle one of "paper"
            and "kuka" in [-pi/2, pi/2], of "zyz" in [0, pi]). At gimbal lock the angle applied
            first (the rightmost factor) is 0.
        """
        return angles_from_rotation(self.rotation, angle_set)

    def xyzabc(self, angle_set: AngleSet) -> np.ndarray:
        """The pose as position and three angles (the inverse of `from_xyzabc`).

        Parameters
        ----------
        angle_set : {"paper", "kuka", "zyz"}
            The angle set, as in `angles`.

        Returns
        -------
        numpy.ndarray (6,)
            [x, y, z] [m], then the three angles [rad] of `angle_set`.
        """
        return np.concatenate([self.position, self.angles(angle_set)])

    def quaternion(self) -> np.ndarray:
        """The rotation as a unit quaternion.

        Returns
        -------
        numpy.ndarray (4,)
            (w, x, y, z), scalar first, with w >= 0.
        """
        return quaternion_from_rotation(self.rotation)

    def __matmul__(self, other: Pose) -> Pose:
        return Pose(self.rotation @ other.position + self.position, self.rotation @ other.rotation)

    def inverse(self) -> Pose:
        """The inverse transform: the parent frame seen from this one.

        Returns
        -------
        Pose
            Position -R^T p [m] and rotation R^T, so that ``pose @ pose.inverse()`` is the
            identity.
        """
        return Pose(-self.rotation.T @ self.position, self.rotation.T)

    def distance(self, other: Pose) -> tuple[float, float]:
        """How far another pose is from this one.

        Parameters
        ----------
        other : Pose
            The other pose, in the same parent frame.

        Returns
        -------
        position_distance : float
            The distance between the origins [m].
        rotation_angle : float
            The angle of the rotation from this orientation to the other's, in [0, pi] [rad].
        """
        return (
            float(np.linalg.norm(other.position - self.position)),
            float(rotation_angle(self.rotation, other.rotation)),
        )

    def __str__(self) -> str:
        x, y, z = self.position
        return f"Pose(x={x:.6f} m, y={y:.6f} m, z={z:.6f} m, rotation={self.rotation.round(6).tolist()})"
