"""so3's conversions through scipy's Rotation: nearest rotation, refused reflections, scalar-first order."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.geometry import so3


def test_matrix_to_quat_takes_the_nearest_rotation_of_a_perturbed_matrix():
    """The orthogonal Procrustes solution U V^T (from the SVD, computed here) is the rotation returned."""
    rng = np.random.default_rng(3)
    R = so3.exp(rng.normal(size=(50, 3)))
    noisy = R + 1e-3 * rng.normal(size=R.shape)
    u, _, vt = np.linalg.svd(noisy)
    np.testing.assert_allclose(so3.quat_to_matrix(so3.matrix_to_quat(noisy)), u @ vt, atol=1e-12)


def test_matrix_to_quat_refuses_reflections():
    with pytest.raises(InputError, match="determinant"):
        so3.matrix_to_quat(np.stack([np.eye(3), np.diag([1.0, 1.0, -1.0])]))


def test_euler_and_quaternions_are_scalar_first_zyx():
    """A yaw of 0.5 rad alone is [cos 0.25, 0, 0, sin 0.25]; roll 0.5 alone is [cos 0.25, sin 0.25, 0, 0]."""
    np.testing.assert_allclose(so3.euler_to_quat([0.0, 0.0, 0.5]), [np.cos(0.25), 0, 0, np.sin(0.25)])
    np.testing.assert_allclose(so3.euler_to_quat([0.5, 0.0, 0.0]), [np.cos(0.25), np.sin(0.25), 0, 0])
    q = so3.quat_conjugate([np.cos(0.25), 0.0, 0.0, -np.sin(0.25)])
    np.testing.assert_allclose(q, [np.cos(0.25), 0, 0, np.sin(0.25)], atol=1e-15)
