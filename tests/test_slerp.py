"""servoarm's rotation conversions and SLERP (servoarm.kinematics.poses) against scipy's Rotation
and Slerp, which the planner used before (scipy.spatial costs about 0.4 s to import).

Tolerance: they do scipy's operations in scipy's order, so here they give its bits; the tests
allow 1e-12 in a unit quaternion or a matrix entry because numpy's elementwise sin, cos and sqrt
may differ from the C library's (which scipy's Cython calls) by an ulp on other processors, and
an ulp there moves an entry by a few 1e-16 after a few products. 1e-12 rad is 2e-12 m at 2 m
reach, far below anything the twin resolves."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from servoarm.io.errors import ServoarmError
from servoarm.kinematics.poses import RotationSlerp, quaternion_from_rotation, rotation_from_quaternion

TOL = 1e-12


def random_rotations(n: int, seed: int) -> Rotation:
    return Rotation.random(n, rng=np.random.default_rng(seed))


def axes(n: int, rng) -> np.ndarray:
    a = rng.normal(size=(n, 3))
    return a / np.linalg.norm(a, axis=1, keepdims=True)


def special_rotations() -> Rotation:
    """Rotations where the conversions switch branch: the identity, half turns (w = 0, where the
    canonical sign falls to x, y, z), turns about one axis, angles next to 0 and pi."""
    quats = [[0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 0]]
    quats += [[1, -1, 0, 0], [0, 1, -1, 0], [-1, 1, 1, 0], [1, 1, 1, 1], [-1, -1, -1, 1]]
    rng = np.random.default_rng(3)
    angles = np.concatenate([[1e-300, 1e-12, 1e-6, 1e-3, 1e-3 * (1 + 1e-12)], np.pi - np.array([0, 1e-12, 1e-6, 1e-3])])
    vectors = axes(len(angles), rng) * angles[:, None]
    return Rotation.concatenate([Rotation.from_quat(quats), Rotation.from_rotvec(vectors)])


def all_rotations() -> Rotation:
    return Rotation.concatenate([random_rotations(20000, 1), special_rotations()])


def test_quaternions_of_matrices_are_scipys():
    r = all_rotations()
    m = r.as_matrix()
    ours = quaternion_from_rotation(m)  # (w, x, y, z), w >= 0: scipy's canonical form
    theirs = Rotation.from_matrix(m).as_quat(canonical=True, scalar_first=True)
    assert np.abs(ours - theirs).max() <= TOL
    assert np.all(ours[:, 0] >= 0)


def test_the_double_cover_gives_one_quaternion():
    r = all_rotations()
    q = r.as_quat(scalar_first=True)
    from_q, from_minus_q = rotation_from_quaternion(q), rotation_from_quaternion(-q)
    assert np.array_equal(from_q, from_minus_q)
    assert np.abs(from_q - r.as_matrix()).max() <= TOL
    assert np.array_equal(quaternion_from_rotation(from_q), quaternion_from_rotation(from_minus_q))


def test_matrices_of_quaternions_normalise_as_scipy():
    q = np.random.default_rng(2).normal(size=(5000, 4)) * 3.7  # not unit length
    theirs = Rotation.from_quat(q, scalar_first=True).as_matrix()
    assert np.abs(rotation_from_quaternion(q) - theirs).max() <= TOL


def test_slightly_skew_matrices_are_orthogonalised_as_scipy():
    # A matrix whose Gram matrix is off the identity by more than 1e-12 stands for the nearest
    # rotation, U V^T of its SVD, as in scipy's from_matrix since 1.14 (check_rotation lets
    # through up to 1e-6); compared with scipy on that nearest rotation, so that the test does
    # not depend on scipy's version.
    rng = np.random.default_rng(4)
    m = random_rotations(2000, 5).as_matrix() + rng.uniform(-1, 1, (2000, 3, 3)) * 3e-7
    u, _, vt = np.linalg.svd(m)
    nearest = Rotation.from_matrix(u @ vt).as_quat(canonical=True, scalar_first=True)
    assert np.abs(quaternion_from_rotation(m) - nearest).max() <= TOL


def near_half_turn_pairs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of rotations whose relative rotation is a turn of pi - delta, delta from 1e-15 up."""
    rng = np.random.default_rng(seed)
    start = random_rotations(n, seed)
    delta = np.geomspace(1e-15, 1e-2, n)
    return start.as_matrix(), (start * Rotation.from_rotvec(axes(n, rng) * (np.pi - delta)[:, None])).as_matrix()


def two_key_cases():
    rng = np.random.default_rng(6)
    r0 = random_rotations(300, 7).as_matrix()
    r1 = random_rotations(300, 8).as_matrix()
    h0, h1 = near_half_turn_pairs(200, 9)
    tiny = (Rotation.from_matrix(r0[:100]) * Rotation.from_rotvec(axes(100, rng) * 1e-9)).as_matrix()
    return np.concatenate([r0, h0, r0[:100], r0[:100]]), np.concatenate([r1, h1, r0[:100], tiny])


def test_slerp_between_two_rotations_is_scipys():
    # random pairs, relative turns next to pi (the sign of w flips there), identical rotations
    # and turns of 1e-9 rad (the rotation-vector series).
    starts, ends = two_key_cases()
    fractions = np.concatenate([[0.0, 1.0, 0.5, 1e-12, 1 - 1e-12], np.random.default_rng(10).uniform(0, 1, 50)])
    worst_keys = worst_between = 0.0
    for r0, r1 in zip(starts, ends):
        ours = RotationSlerp([0.0, 1.0], np.stack([r0, r1]))(fractions)
        theirs = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([r0, r1])))(fractions).as_matrix()
        worst_between = max(worst_between, float(np.abs(ours - theirs).max()))
        worst_keys = max(worst_keys, float(np.abs(ours[:2] - [r0, r1]).max()))
    assert worst_between <= TOL
    assert worst_keys <= 1e-15 * 10  # the keys themselves, to rounding of the round trip


def test_slerp_takes_the_shorter_way_at_constant_rate():
    r0, r1 = near_half_turn_pairs(200, 11)
    f = np.linspace(0, 1, 11)
    for a, b in zip(r0, r1):
        turned = RotationSlerp([0.0, 1.0], np.stack([a, b]))(f)
        angle = Rotation.from_matrix(a.T @ turned).magnitude()
        total = Rotation.from_matrix(a.T @ b).magnitude()
        assert np.abs(angle - f * total).max() <= 1e-9  # at most pi: the shorter way round


def test_slerp_over_key_times_is_scipys():
    rng = np.random.default_rng(12)
    keys = Rotation.concatenate([random_rotations(400, 13), Rotation.identity(3), special_rotations()])
    h0, h1 = near_half_turn_pairs(100, 14)
    matrices = np.concatenate([keys.as_matrix(), np.stack([h0, h1], axis=1).reshape(-1, 3, 3)])
    times = np.cumsum(rng.uniform(1e-3, 2.0, len(matrices)))
    between = rng.uniform(times[0], times[-1], 50000)
    interpolator = RotationSlerp(times, matrices)
    reference = Slerp(times, Rotation.from_matrix(matrices))
    at_keys = interpolator(times)
    assert np.abs(at_keys - reference(times).as_matrix()).max() <= TOL
    assert np.abs(at_keys - matrices).max() <= 1e-14  # the keys, to the rounding of the round trip
    assert np.abs(interpolator(between) - reference(between).as_matrix()).max() <= TOL
    steps = (Rotation.from_matrix(matrices[:-1]).inv() * Rotation.from_matrix(matrices[1:])).magnitude()
    assert np.abs(interpolator.step_angles - steps).max() <= TOL


@pytest.mark.parametrize(
    "times, at, needle",
    [
        ([0.0], [0.0], "at least 2"),
        ([0.0, 0.0], [0.0], "strictly increasing"),
        ([0.0, np.nan, 2.0], [0.0], "strictly increasing"),
        ([0.0, 1.0], [1.5], "time 1.5 is outside"),
        ([0.0, 1.0], [np.nan], "time nan is outside"),
    ],
)
def test_bad_slerp_input_is_named(times, at, needle):
    with pytest.raises(ServoarmError, match=needle):
        RotationSlerp(times, np.repeat(np.eye(3)[None], len(times), axis=0))(at)
