"""Quaternions, rotation matrices, Euler angles, rotation vectors, E_b^n and the lever arm, against scipy's
Rotation (an independent implementation), the lecture's axis-angle definition and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from locmap.errors import InputError
from locmap.geometry import so3
from locmap.geometry.angles import wrap

component = st.floats(-1.0, 1.0, allow_nan=False)
quats = (
    st.tuples(component, component, component, component)
    .map(np.array)
    .filter(lambda q: np.linalg.norm(q) > 0.1)
)
rotvecs = st.tuples(component, component, component).map(lambda v: 3.1 * np.array(v) / np.sqrt(3))
rpys = st.tuples(
    st.floats(-np.pi, np.pi, exclude_max=True),
    st.floats(-1.5, 1.5),
    st.floats(-np.pi, np.pi, exclude_max=True),
).map(np.array)


def canonical(q):
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def assert_same_quat(p, q, atol=1e-12):
    """Equal unit quaternions up to the sign (q and -q are the same rotation; w = 0 leaves the sign open)."""
    p, q = canonical(p), canonical(q)
    assert min(np.abs(p - q).max(), np.abs(p + q).max()) < atol, (p, q)


def assert_same_angles(a, b, atol=1e-9):
    np.testing.assert_allclose(wrap(np.asarray(a) - b), 0.0, atol=atol)


def random_rotations(n, seed):
    return Rotation.random(n, rng=np.random.default_rng(seed))


def test_lecture_formula_is_the_rotation_about_the_direction_cosines():
    """q = [cos(d/2), cos a sin(d/2), cos b sin(d/2), cos c sin(d/2)]: rotation by d about the axis with
    direction cosines cos a, cos b, cos c (the lecture), compared with Rodrigues' formula written out here."""
    rng = np.random.default_rng(5)
    axis = rng.standard_normal((100, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    d = rng.uniform(-np.pi, np.pi, 100)
    q = np.column_stack([np.cos(d / 2), axis * np.sin(d / 2)[:, None]])
    x, y, z, o = axis[:, 0], axis[:, 1], axis[:, 2], np.zeros(100)
    K = np.stack([np.stack([o, -z, y], -1), np.stack([z, o, -x], -1), np.stack([-y, x, o], -1)], 1)
    R = np.eye(3) + np.sin(d)[:, None, None] * K + (1 - np.cos(d))[:, None, None] * (K @ K)
    np.testing.assert_allclose(K[0] @ np.array([1.0, 2.0, 3.0]), np.cross(axis[0], [1.0, 2.0, 3.0]))
    np.testing.assert_allclose(so3.quat_to_matrix(q), R, atol=1e-12)


@given(quats)
def test_quat_to_matrix_equals_scipy_and_is_orthonormal(q):
    R = so3.quat_to_matrix(q)
    np.testing.assert_allclose(R, Rotation.from_quat(q, scalar_first=True).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


@given(quats)
def test_matrix_quat_round_trip_with_nonnegative_scalar(q):
    back = so3.matrix_to_quat(so3.quat_to_matrix(q))
    assert back[0] >= 0
    assert_same_quat(back, q)


def test_matrix_to_quat_is_accurate_near_half_turns():
    """Where w ~ 0 a trace-only formula divides by ~0; Shepperd's choice of the largest component does not."""
    axes = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -2, 3], [-1, 1, 1]], float)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    for angle in (np.pi, np.pi - 1e-7, np.pi - 1e-3):
        rot = Rotation.from_rotvec(axes * angle)
        q = so3.matrix_to_quat(rot.as_matrix())
        np.testing.assert_allclose(q, rot.as_quat(canonical=True, scalar_first=True), atol=1e-12)
        np.testing.assert_allclose(so3.quat_to_matrix(q), rot.as_matrix(), atol=1e-12)


@given(quats, quats)
def test_quat_multiply_composes_rotations(p, q):
    pq = so3.quat_multiply(p, q)
    np.testing.assert_allclose(
        so3.quat_to_matrix(pq), so3.quat_to_matrix(p) @ so3.quat_to_matrix(q), atol=1e-12
    )
    ref = Rotation.from_quat(p, scalar_first=True) * Rotation.from_quat(q, scalar_first=True)
    assert_same_quat(pq, ref.as_quat(scalar_first=True))
    unit = canonical(p)
    np.testing.assert_allclose(so3.quat_multiply(unit, so3.quat_conjugate(unit)), [1, 0, 0, 0], atol=1e-12)


@given(rpys)
def test_euler_equals_scipy_intrinsic_zyx(rpy):
    ref = Rotation.from_euler("ZYX", rpy[::-1])
    np.testing.assert_allclose(so3.euler_to_matrix(rpy), ref.as_matrix(), atol=1e-12)
    q = so3.euler_to_quat(rpy)
    assert q[0] >= 0
    assert_same_quat(q, ref.as_quat(scalar_first=True))
    assert_same_angles(so3.matrix_to_euler(ref.as_matrix()), rpy)
    assert_same_angles(so3.quat_to_euler(q), rpy)


def test_euler_of_random_rotations_equals_scipy():
    rot = random_rotations(500, 6)
    rpy = so3.matrix_to_euler(rot.as_matrix())
    np.testing.assert_allclose(rpy, rot.as_euler("ZYX")[:, ::-1], atol=1e-10)
    assert np.all(rpy[:, [0, 2]] >= -np.pi) and np.all(rpy[:, [0, 2]] < np.pi)
    np.testing.assert_allclose(so3.quat_to_euler(so3.from_scipy(rot)), rpy, atol=1e-10)


@pytest.mark.parametrize("pitch", [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9, -np.pi / 2 + 1e-12])
def test_euler_round_trip_at_gimbal_lock(pitch):
    for roll, yaw in [(0.3, -1.2), (-2.5, 2.9), (0.0, 0.0)]:
        R = so3.euler_to_matrix([roll, pitch, yaw])
        rpy = so3.matrix_to_euler(R)
        assert rpy[1] == pytest.approx(pitch, abs=1e-7)
        np.testing.assert_allclose(so3.euler_to_matrix(rpy), R, atol=1e-12)


def test_euler_rate_matrix_equals_finite_differences_of_euler_angles():
    """Rotate at body rate omega for dt (R -> R exp(omega dt)); the Euler angles change by E_b^n omega dt."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        rpy = np.array([rng.uniform(-3, 3), rng.uniform(-1.4, 1.4), rng.uniform(-3, 3)])
        omega = rng.standard_normal(3)
        R = so3.euler_to_matrix(rpy)
        h = 1e-6
        plus = so3.matrix_to_euler(R @ so3.exp(omega * h))
        minus = so3.matrix_to_euler(R @ so3.exp(-omega * h))
        rates = wrap(plus - minus) / (2 * h)
        np.testing.assert_allclose(so3.euler_rate_matrix(rpy[0], rpy[1]) @ omega, rates, rtol=1e-6, atol=1e-6)


def test_euler_rate_matrix_is_vectorized_and_fails_clearly_at_the_singularity():
    roll, pitch = np.array([0.1, -0.5, 2.0]), np.array([0.3, 1.0, -1.2])
    E = so3.euler_rate_matrix(roll, pitch)
    assert E.shape == (3, 3, 3)
    np.testing.assert_allclose(E[1], so3.euler_rate_matrix(-0.5, 1.0))
    np.testing.assert_allclose(so3.euler_rate_matrix(0.0, 0.0), np.eye(3), atol=1e-15)
    with pytest.raises(InputError, match="pitch"):
        so3.euler_rate_matrix(0.2, np.array([0.0, np.pi / 2]))


@given(rotvecs)
def test_exp_log_equal_scipy_rotation_vectors(phi):
    R = so3.exp(phi)
    np.testing.assert_allclose(R, Rotation.from_rotvec(phi).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(so3.log(R), phi, atol=1e-9)


@pytest.mark.parametrize(
    "angle", [0.0, 1e-12, 1e-6, 9.99e-5, 1.0001e-4, 1.0, 3.0, np.pi - 1e-6, np.pi - 1e-10]
)
def test_exp_log_round_trip_near_zero_and_half_turn(angle):
    axes = np.array([[1, 0, 0], [0, 0, -1], [1, -2, 3], [-3, 1, 1]], float)
    phi = angle * axes / np.linalg.norm(axes, axis=1, keepdims=True)
    R = so3.exp(phi)
    np.testing.assert_allclose(R, Rotation.from_rotvec(phi).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(so3.log(R), phi, atol=5e-9 if angle > 3 else 1e-13)


def test_log_of_a_half_turn_has_angle_pi():
    for axis in np.eye(3):
        phi = so3.log(so3.exp(np.pi * axis))
        assert np.linalg.norm(phi) == pytest.approx(np.pi)
        np.testing.assert_allclose(np.abs(phi), np.pi * axis, atol=1e-12)


@given(st.tuples(component, component, component).map(np.array), st.tuples(component, component, component))
def test_hat_is_the_cross_product_and_vee_inverts_it(a, b):
    np.testing.assert_allclose(so3.hat(a) @ np.array(b), np.cross(a, b), atol=1e-15)
    np.testing.assert_allclose(so3.vee(so3.hat(a)), a)


def test_lever_arm():
    R = so3.euler_to_matrix([0.0, 0.0, np.pi / 2])  # body x points north-east frame's y
    np.testing.assert_allclose(
        so3.lever_arm([10.0, 20.0, 1.0], R, [1.0, 0.0, 0.5]), [10.0, 21.0, 1.5], atol=1e-12
    )
    rot = random_rotations(10, 8)
    p, lever = np.arange(30.0).reshape(10, 3), np.array([0.3, -0.2, 1.1])
    np.testing.assert_allclose(so3.lever_arm(p, rot.as_matrix(), lever), p + rot.apply(lever), atol=1e-12)


def test_scipy_conversion_is_scalar_first():
    r = so3.to_scipy([np.cos(0.25), np.sin(0.25), 0.0, 0.0])  # 0.5 rad about x
    np.testing.assert_allclose(r.as_rotvec(), [0.5, 0.0, 0.0], atol=1e-15)
    rot = random_rotations(20, 9)
    q = so3.from_scipy(rot)
    assert q.shape == (20, 4) and np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(so3.quat_to_matrix(q), rot.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(so3.to_scipy(q).as_matrix(), rot.as_matrix(), atol=1e-12)


def test_vectorized_over_leading_axes():
    rot = random_rotations(24, 10)
    q = so3.from_scipy(rot).reshape(2, 3, 4, 4)
    R = so3.quat_to_matrix(q)
    assert R.shape == (2, 3, 4, 3, 3)
    np.testing.assert_allclose(R.reshape(24, 3, 3), rot.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(so3.matrix_to_quat(R), q, atol=1e-12)
    np.testing.assert_allclose(so3.exp(so3.log(R)), R, atol=1e-12)
    np.testing.assert_allclose(so3.euler_to_matrix(so3.matrix_to_euler(R)), R, atol=1e-12)
    assert so3.quat_multiply(q, q[0, 0, 0]).shape == (2, 3, 4, 4)


def test_bad_inputs_raise_input_error():
    with pytest.raises(InputError, match="quat"):
        so3.quat_to_matrix(np.zeros(3))
    with pytest.raises(InputError, match="non-zero"):
        so3.quat_to_matrix(np.zeros(4))
    with pytest.raises(InputError, match="matrix"):
        so3.matrix_to_quat(np.eye(4))
    with pytest.raises(InputError, match="rpy"):
        so3.euler_to_matrix([0.1, 0.2])
    with pytest.raises(InputError, match="R_nav_body"):
        so3.lever_arm(np.zeros(3), np.eye(2), np.zeros(3))
    with pytest.raises(InputError, match="do not broadcast"):
        so3.quat_multiply(np.ones((3, 4)), np.ones((2, 4)))
    with pytest.raises(InputError, match="Rotation"):
        so3.from_scipy(np.eye(3))
