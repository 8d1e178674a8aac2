"""SE(2) pose operations: group laws, exp/log, matrices and Jacobians, checked against GTSAM's Pose2,
closed forms and finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import reference
from locmap.errors import InputError
from locmap.geometry import se2
from locmap.geometry.angles import wrap

coord = st.floats(-50.0, 50.0, allow_nan=False)
angle = st.floats(-np.pi, np.pi, allow_nan=False, exclude_max=True)
poses = st.tuples(coord, coord, angle).map(np.array)


def assert_pose_close(p, q, atol=1e-9):
    """Equal poses: positions close and headings close on the circle."""
    np.testing.assert_allclose(p[..., :2], q[..., :2], atol=atol)
    np.testing.assert_allclose(wrap(p[..., 2] - q[..., 2]), 0.0, atol=atol)


@given(poses, poses, poses)
def test_group_laws(a, b, c):
    assert_pose_close(se2.compose(se2.compose(a, b), c), se2.compose(a, se2.compose(b, c)))
    assert_pose_close(se2.compose(a, se2.inverse(a)), np.zeros(3))
    assert_pose_close(se2.compose(se2.inverse(a), a), np.zeros(3))
    assert_pose_close(se2.compose(a, np.zeros(3)), a)
    assert_pose_close(se2.relative(a, b), se2.compose(se2.inverse(a), b))
    assert_pose_close(se2.compose(a, se2.relative(a, b)), b)


@given(poses, poses)
def test_matrices_are_homomorphic(a, b):
    np.testing.assert_allclose(
        se2.to_matrix(se2.compose(a, b)), se2.to_matrix(a) @ se2.to_matrix(b), atol=1e-9
    )
    np.testing.assert_allclose(se2.to_matrix(se2.inverse(a)), np.linalg.inv(se2.to_matrix(a)), atol=1e-9)
    assert_pose_close(se2.from_matrix(se2.to_matrix(a)), a)


@given(poses, st.tuples(coord, coord).map(np.array))
def test_transform_points_is_the_homogeneous_product(a, p):
    expected = (se2.to_matrix(a) @ np.append(p, 1.0))[:2]
    np.testing.assert_allclose(se2.transform_points(a, p), expected, atol=1e-9)


@given(st.tuples(coord, coord, st.floats(-3.1, 3.1)).map(np.array))
def test_exp_log_round_trip(xi):
    np.testing.assert_allclose(se2.log(se2.exp(xi)), xi, atol=1e-9)


@given(poses)
def test_log_exp_round_trip(a):
    assert_pose_close(se2.exp(se2.log(a)), a)


@pytest.mark.parametrize("w", [0.0, 1e-12, -3e-7, 9.9e-5, 1.01e-4, 0.3, -2.0, np.pi - 1e-9, -np.pi])
def test_exp_is_the_flow_of_a_constant_twist(w):
    """exp(xi) equals integrating x' = R(theta) v, theta' = w over unit time, near and far from w = 0."""
    v = np.array([0.7, -0.4])
    steps = 20000
    t = (np.arange(steps) + 0.5) / steps
    c, s = np.cos(w * t), np.sin(w * t)
    xy = np.array([np.mean(c * v[0] - s * v[1]), np.mean(s * v[0] + c * v[1])])  # midpoint rule
    assert_pose_close(se2.exp(np.array([*v, w])), np.array([*xy, w]), atol=1e-8)


def test_equal_to_gtsam_pose2():
    gtsam = reference("gtsam")
    rng = np.random.default_rng(3)
    a = np.column_stack([rng.uniform(-10, 10, (50, 2)), rng.uniform(-np.pi, np.pi, 50)])
    b = np.column_stack([rng.uniform(-10, 10, (50, 2)), rng.uniform(-np.pi, np.pi, 50)])
    pts = rng.uniform(-5, 5, (50, 2))
    ours = {
        "compose": se2.compose(a, b),
        "between": se2.relative(a, b),
        "inverse": se2.inverse(a),
        "log": se2.log(a),
        "exp": se2.exp(b),
    }
    for i in range(50):
        pa, pb = gtsam.Pose2(*a[i]), gtsam.Pose2(*b[i])
        ref = {
            "compose": pa.compose(pb),
            "between": pa.between(pb),
            "inverse": pa.inverse(),
            "log": gtsam.Pose2.Logmap(pa),
            "exp": gtsam.Pose2.Expmap(b[i]),
        }
        for k, r in ref.items():
            r = r if isinstance(r, np.ndarray) else np.array([r.x(), r.y(), r.theta()])
            assert_pose_close(ours[k][i], r, atol=1e-10)
        np.testing.assert_allclose(se2.transform_points(a[i], pts[i]), pa.transformFrom(pts[i]), atol=1e-10)
        np.testing.assert_allclose(se2.to_matrix(a[i]), pa.matrix(), atol=1e-12)


@given(poses, poses)
def test_compose_jacobians_equal_finite_differences(a, b):
    ja, jb = se2.compose_jacobians(a, b)
    h = 1e-6
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        num_a = se2.compose(a + d, b) - se2.compose(a - d, b)
        num_b = se2.compose(a, b + d) - se2.compose(a, b - d)
        for num in (num_a, num_b):
            num[2] = wrap(num[2])
        np.testing.assert_allclose(num_a / (2 * h), ja[:, k], atol=1e-6)
        np.testing.assert_allclose(num_b / (2 * h), jb[:, k], atol=1e-6)


def test_broadcasting_over_leading_axes():
    rng = np.random.default_rng(4)
    a = rng.uniform(-1, 1, (4, 1, 3))
    b = rng.uniform(-1, 1, (5, 3))
    c = se2.compose(a, b)
    assert c.shape == (4, 5, 3)
    assert_pose_close(c[2, 3], se2.compose(a[2, 0], b[3]))
    ja, jb = se2.compose_jacobians(a, b)
    assert ja.shape == jb.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(ja[1, 2], se2.compose_jacobians(a[1, 0], b[2])[0])
    assert se2.transform_points(b, np.zeros((7, 1, 2))).shape == (7, 5, 2)
    assert se2.to_matrix(a).shape == (4, 1, 3, 3)
    assert_pose_close(se2.log(se2.exp(a)), a)


def test_bad_shapes_raise_input_error():
    with pytest.raises(InputError, match=r"a must have shape \(\.\.\., 3\)"):
        se2.compose(np.zeros(2), np.zeros(3))
    with pytest.raises(InputError, match="points"):
        se2.transform_points(np.zeros(3), np.zeros((4, 3)))
    with pytest.raises(InputError, match="do not broadcast"):
        se2.relative(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(InputError, match="matrix"):
        se2.from_matrix(np.eye(4))
    with pytest.raises(InputError, match="numeric"):
        se2.inverse(["a", "b", "c"])
