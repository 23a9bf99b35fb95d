import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from servoarm.io.errors import ServoarmError
from servoarm.kinematics.poses import (
    ANGLE_SETS,
    Pose,
    angles_from_rotation,
    matrices_from_xyzabc,
    quaternion_from_rotation,
    rotation_angle,
    rotation_from_angles,
    rotation_from_quaternion,
    xyzabc_from_matrices,
)


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@pytest.mark.parametrize("angle_set", ANGLE_SETS)
def test_rotations_from_angles_are_scipys_to_the_bit(angle_set):
    # servoarm builds them without scipy (whose import costs most of a short command); every
    # result it gave with scipy's Rotation.from_euler must stay as it was, to the last bit.
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(7)
    angles = np.concatenate(
        [rng.uniform(-7, 7, (20000, 3)), np.round(rng.uniform(-7, 7, (2000, 3)) / (np.pi / 4)) * (np.pi / 4)]
    )
    seq = "ZYZ" if angle_set == "zyz" else "ZYX"
    values = angles[:, ::-1] if angle_set == "paper" else angles
    assert np.array_equal(rotation_from_angles(angles, angle_set), Rotation.from_euler(seq, values).as_matrix())


def test_angle_sets_follow_their_definitions():
    a, b, c = 0.3, -0.7, 1.9
    assert np.allclose(rotation_from_angles([a, b, c], "paper"), rz(c) @ ry(b) @ rx(a), atol=1e-15)
    assert np.allclose(rotation_from_angles([a, b, c], "kuka"), rz(a) @ ry(b) @ rx(c), atol=1e-15)
    assert np.allclose(rotation_from_angles([a, b, c], "zyz"), rz(a) @ ry(b) @ rz(c), atol=1e-15)


def test_paper_p2_is_p1_turned_about_base_z():
    p1 = Pose.from_xyzabc([1.3975, 0, 1.3469, 0, np.pi / 2, 0], "paper")
    p2 = Pose.from_xyzabc([0, 1.3975, 1.3469, 0, np.pi / 2, np.pi / 2], "paper")
    assert np.allclose(rz(np.pi / 2) @ p1.rotation, p2.rotation, atol=1e-15)
    assert np.allclose(rz(np.pi / 2) @ p1.position, p2.position, atol=1e-15)


@pytest.mark.parametrize("angle_set,lock", [("paper", 1), ("kuka", 1), ("zyz", 0)])
@pytest.mark.parametrize("sign", [1, -1])
def test_gimbal_lock_sets_the_first_applied_angle_to_zero(angle_set, lock, sign):
    mid = sign * np.pi / 2 if lock else (0.0 if sign > 0 else np.pi)
    values = [0.4, mid, 1.1]
    r = rotation_from_angles(values, angle_set)
    got = angles_from_rotation(r, angle_set)
    inner = 0 if angle_set == "paper" else 2  # the angle of the rightmost factor
    assert got[inner] == pytest.approx(0.0, abs=1e-15)
    assert np.allclose(rotation_from_angles(got, angle_set), r, atol=1e-15)


def test_paper_gimbal_lock_writes_p2_as_the_paper_does():
    r = rotation_from_angles([0, np.pi / 2, np.pi / 2], "paper")
    assert np.allclose(angles_from_rotation(r, "paper"), [0, np.pi / 2, np.pi / 2], atol=1e-15)


angle = st.floats(-np.pi, np.pi, allow_nan=False)
near_lock = st.sampled_from([0.0, 1e-15, 1e-13, 1e-11, 1e-9, 1e-7, 1e-5, 1e-3])


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(ANGLE_SETS), angle, angle, angle, near_lock, st.sampled_from([1, -1]))
def test_angles_round_trip_to_rounding_also_next_to_gimbal_lock(angle_set, a, b, c, eps, sign):
    for mid in (b, (sign * np.pi / 2 - sign * eps) if angle_set != "zyz" else (eps if sign > 0 else np.pi - eps)):
        r = rotation_from_angles([a, mid, c], angle_set)
        back = rotation_from_angles(angles_from_rotation(r, angle_set), angle_set)
        # 1e-12 rad is the documented snap at exact lock; everything else is rounding.
        assert np.abs(back - r).max() < 5e-12


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 1e-3))
def test_quaternion_round_trip(values):
    q = np.array(values) / np.linalg.norm(values)
    q = q if q[0] >= 0 else -q
    r = rotation_from_quaternion(q)
    assert np.allclose(quaternion_from_rotation(r), q, atol=1e-12) or abs(q[0]) < 1e-9


def test_quaternion_convention_is_wxyz():
    r = rotation_from_quaternion([np.cos(0.25), 0, 0, np.sin(0.25)])
    assert np.allclose(r, rz(0.5), atol=1e-15)


def test_rotation_angle_is_accurate_small_and_large():
    for a in (1e-9, 1e-4, 0.5, 3.0, np.pi):
        assert rotation_angle(np.eye(3), rx(a)) == pytest.approx(a, rel=1e-9)


def test_xyzabc_batch_round_trip():
    rng = np.random.default_rng(0)
    v = np.concatenate([rng.uniform(-2, 2, (100, 3)), rng.uniform(-3, 3, (100, 3))], axis=1)
    t = matrices_from_xyzabc(v, "kuka")
    assert np.allclose(matrices_from_xyzabc(xyzabc_from_matrices(t, "kuka"), "kuka"), t, atol=1e-14)


def test_pose_algebra():
    a = Pose.from_xyzabc([1, 2, 3, 0.1, 0.2, 0.3], "paper")
    b = Pose.from_xyzabc([-1, 0.5, 2, -0.4, 0.9, 2.0], "zyz")
    assert np.allclose((a @ b).matrix, a.matrix @ b.matrix, atol=1e-14)
    assert np.allclose((a @ a.inverse()).matrix, np.eye(4), atol=1e-14)
    d_pos, d_rot = a.distance(a)
    assert d_pos == 0 and d_rot < 1e-15


@pytest.mark.parametrize(
    "call,needle",
    [
        (lambda: rotation_from_angles([0, 0, 0], "xyz"), "angle set 'xyz' is unknown; allowed: paper, kuka, zyz"),
        (lambda: rotation_from_angles([0, np.nan, 0], "paper"), "non-finite"),
        (lambda: rotation_from_angles([0, 0], "paper"), "shape (2,)"),
        (lambda: angles_from_rotation(np.diag([1, 1, -1]), "paper"), "not a rotation matrix"),
        (lambda: angles_from_rotation(2 * np.eye(3), "kuka"), "not a rotation matrix"),
        (lambda: rotation_from_quaternion([0, 0, 0, 0]), "zero length"),
        (lambda: Pose.from_matrix(np.ones((4, 4))), "last row"),
        (lambda: Pose([0, 0, "x"], np.eye(3)), "position"),
    ],
)
def test_bad_input_gives_a_clear_error(call, needle):
    with pytest.raises(ServoarmError) as info:
        call()
    assert needle in str(info.value)


@pytest.mark.parametrize("count", [1, 64, 65, 5000])  # both sides of the switch to column arithmetic
def test_a_batch_with_one_reflection_or_skewed_matrix_is_refused(count):
    from servoarm.kinematics.poses import check_rotation, rotation_from_angles

    good = rotation_from_angles(np.random.default_rng(count).uniform(-3, 3, (count, 3)), "paper")
    assert check_rotation(good) is not None
    reflected, skewed = good.copy(), good.copy()
    reflected[count // 2] = reflected[count // 2] @ np.diag([1.0, 1.0, -1.0])
    skewed[-1, 0, 1] += 2e-6  # beyond the tolerance of 1e-6
    with pytest.raises(ServoarmError, match=r"orthonormality error (0\.00e\+00|\d\.\d\de-1[5-7]), .*determinant"):
        check_rotation(reflected)  # orthonormal: refused for its determinant, -1
    with pytest.raises(ServoarmError, match=r"orthonormality error [1-9]\.\d\de-06, allowed 1e-06"):
        check_rotation(skewed)
