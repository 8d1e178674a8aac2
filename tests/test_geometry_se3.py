"""SE(3) transforms: group laws, xyz+quaternion round trips and exp/log, against GTSAM's Pose3 and the
matrix exponential (scipy.linalg.expm of the 4x4 twist matrix)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from conftest import reference
from locmap.errors import InputError
from locmap.geometry import se3, so3

unit = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(unit, unit, unit).map(np.array)
twists = st.tuples(vec3, vec3).map(lambda rv: np.concatenate([20.0 * rv[0], 3.1 / np.sqrt(3) * rv[1]]))
transforms = twists.map(se3.exp)


def twist_matrix(xi):
    """The 4x4 element of se(3): [[hat(phi), rho], [0, 0]]."""
    m = np.zeros((4, 4))
    m[:3, :3] = so3.hat(xi[3:])
    m[:3, 3] = xi[:3]
    return m


@given(transforms, transforms, transforms)
def test_group_laws(a, b, c):
    np.testing.assert_allclose(
        se3.compose(se3.compose(a, b), c), se3.compose(a, se3.compose(b, c)), atol=1e-9
    )
    np.testing.assert_allclose(se3.compose(a, se3.inverse(a)), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(se3.inverse(a), np.linalg.inv(a), atol=1e-9)
    np.testing.assert_allclose(se3.compose(a, se3.relative(a, b)), b, atol=1e-9)


@given(twists)
def test_exp_equals_the_matrix_exponential_and_log_inverts_it(xi):
    T = se3.exp(xi)
    np.testing.assert_allclose(T, expm(twist_matrix(xi)), atol=1e-9)
    np.testing.assert_allclose(se3.log(T), xi, atol=1e-8)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 5e-5, 1.5e-4, 0.5, 3.0, np.pi - 1e-7])
def test_exp_log_near_zero_and_half_turn(angle):
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    xi = np.concatenate([[0.3, -1.0, 2.0], angle * axis])
    T = se3.exp(xi)
    np.testing.assert_allclose(T, expm(twist_matrix(xi)), atol=1e-12)
    np.testing.assert_allclose(se3.log(T), xi, atol=1e-6 if angle > 3 else 1e-12)


@given(vec3, st.tuples(unit, unit, unit, unit).map(np.array).filter(lambda q: np.linalg.norm(q) > 0.1))
def test_xyz_quat_round_trip(xyz, quat):
    T = se3.from_xyz_quat(xyz, quat)
    np.testing.assert_allclose(T[:3, :3], Rotation.from_quat(quat, scalar_first=True).as_matrix(), atol=1e-12)
    back_xyz, back_quat = se3.to_xyz_quat(T)
    np.testing.assert_allclose(back_xyz, xyz)
    np.testing.assert_allclose(so3.quat_to_matrix(back_quat), T[:3, :3], atol=1e-12)
    assert back_quat[0] >= 0


@given(transforms, vec3)
def test_transform_points_is_the_homogeneous_product(T, p):
    np.testing.assert_allclose(se3.transform_points(T, p), (T @ np.append(p, 1.0))[:3], atol=1e-12)


def test_equal_to_gtsam_pose3():
    gtsam = reference("gtsam")
    rng = np.random.default_rng(11)
    rot = Rotation.random(40, rng=rng)
    rotvec = rot.as_rotvec()
    xi = np.column_stack([rng.uniform(-5, 5, (40, 3)), rotvec])
    a = se3.exp(xi)
    b = se3.exp(xi[::-1])
    pts = rng.uniform(-3, 3, (40, 3))
    for i in range(40):
        pa, pb = gtsam.Pose3(a[i]), gtsam.Pose3(b[i])
        # GTSAM orders its twists [omega, v]; ours are [rho, phi]
        np.testing.assert_allclose(gtsam.Pose3.Expmap(np.r_[xi[i, 3:], xi[i, :3]]).matrix(), a[i], atol=1e-10)
        np.testing.assert_allclose(
            np.r_[gtsam.Pose3.Logmap(pa)[3:], gtsam.Pose3.Logmap(pa)[:3]], xi[i], atol=1e-9
        )
        np.testing.assert_allclose(pa.compose(pb).matrix(), se3.compose(a[i], b[i]), atol=1e-10)
        np.testing.assert_allclose(pa.between(pb).matrix(), se3.relative(a[i], b[i]), atol=1e-10)
        np.testing.assert_allclose(pa.inverse().matrix(), se3.inverse(a[i]), atol=1e-10)
        np.testing.assert_allclose(pa.transformFrom(pts[i]), se3.transform_points(a[i], pts[i]), atol=1e-10)


def test_vectorized_over_leading_axes():
    rng = np.random.default_rng(12)
    xi = rng.uniform(-1, 1, (3, 4, 6))
    T = se3.exp(xi)
    assert T.shape == (3, 4, 4, 4)
    np.testing.assert_allclose(T[2, 1], se3.exp(xi[2, 1]))
    np.testing.assert_allclose(se3.log(T), xi, atol=1e-12)
    np.testing.assert_allclose(se3.compose(T, se3.inverse(T[0])), T @ np.linalg.inv(T[0]), atol=1e-12)
    assert se3.transform_points(T[:, :1], rng.uniform(size=(5, 3))).shape == (3, 5, 3)
    xyz, quat = se3.to_xyz_quat(T)
    assert xyz.shape == (3, 4, 3) and quat.shape == (3, 4, 4)
    np.testing.assert_allclose(se3.from_xyz_quat(xyz, quat), T, atol=1e-12)
    assert se3.from_xyz_quat(np.zeros((6, 3)), [1.0, 0.0, 0.0, 0.0]).shape == (6, 4, 4)


def test_bad_shapes_raise_input_error():
    with pytest.raises(InputError, match="T_a_b"):
        se3.compose(np.eye(3), np.eye(4))
    with pytest.raises(InputError, match="points_b"):
        se3.transform_points(np.eye(4), np.zeros((5, 2)))
    with pytest.raises(InputError, match="xi"):
        se3.exp(np.zeros(3))
    with pytest.raises(InputError, match="do not broadcast"):
        se3.relative(np.tile(np.eye(4), (3, 1, 1)), np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(InputError, match="quat"):
        se3.from_xyz_quat(np.zeros(3), np.zeros(3))
