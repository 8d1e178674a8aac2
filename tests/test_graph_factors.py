"""Graph SLAM factors: analytic Jacobians against central differences on the factors' own tangent spaces;
robust kernels against their closed forms; initialization against exact, noise-free graphs."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation.jacobians import numerical_jacobian
from locmap.geometry import se3
from locmap.slam.graph import factors as fx
from locmap.slam.graph.initialization import chordal, lago, spanning_tree
from locmap.slam.graph.kernels import Kernel


def _random_values(rng, dim, n=4, m=3, point_dim=2):
    if dim == 2:
        poses = np.column_stack([rng.normal(0, 3, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    else:
        poses = se3.exp(np.column_stack([rng.normal(0, 3, (n, 3)), rng.normal(0, 1, (n, 3))]))
    return fx.Values(poses, rng.normal(0, 5, (m, point_dim)))


def _factor(kind, rng):
    n = 4
    if kind == "between2":
        z = np.column_stack([rng.normal(0, 1, (n, 2)), rng.uniform(-3, 3, n)])
        return fx.Between2D(np.array([[0, 1], [1, 2], [3, 0], [2, 3]]), z, np.tile(np.eye(3), (n, 1, 1)))
    if kind == "prior2":
        z = np.column_stack([rng.normal(0, 1, (n, 2)), rng.uniform(-3, 3, n)])
        return fx.Prior2D(np.arange(n)[:, None], z, np.tile(np.eye(3), (n, 1, 1)))
    if kind == "gps2":
        return fx.Position2D(np.arange(n)[:, None], rng.normal(0, 3, (n, 2)), np.tile(np.eye(2), (n, 1, 1)))
    if kind == "br2":
        z = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(1, 5, n)])
        return fx.BearingRange2D(np.array([[0, 1], [1, 2], [3, 0], [2, 2]]), z, np.tile(np.eye(2), (n, 1, 1)))
    if kind == "xy2":
        return fx.PointInPose2D(
            np.array([[0, 1], [1, 2], [3, 0], [2, 2]]),
            rng.normal(0, 2, (n, 2)),
            np.tile(np.eye(2), (n, 1, 1)),
        )
    if kind == "xyz3":
        keys = np.array([[0, 1], [1, 2], [3, 0], [2, 2]])
        return fx.PointInPose3D(keys, rng.normal(0, 2, (n, 3)), np.tile(np.eye(3), (n, 1, 1)))
    Z = se3.exp(np.column_stack([rng.normal(0, 1, (n, 3)), rng.normal(0, 0.5, (n, 3))]))
    return fx.Between3D(np.array([[0, 1], [1, 2], [3, 0], [2, 3]]), Z, np.tile(np.eye(6), (n, 1, 1)))


@pytest.mark.parametrize("kind", ["between2", "prior2", "gps2", "br2", "xy2", "between3", "xyz3"])
def test_jacobians_match_central_differences(kind):
    rng = np.random.default_rng(7)
    dim = 3 if kind.endswith("3") else 2
    values = _random_values(rng, dim, point_dim=dim)
    f = _factor(kind, rng)
    _, J = f.linearize(values)
    d = values.pose_dof
    for a, kind_a in enumerate(f.kinds):
        for n in range(len(f.keys)):
            var = f.keys[n, a]

            def residual(delta, n=n, var=var, kind_a=kind_a):
                dp = np.zeros((len(values.poses), d))
                dl = np.zeros_like(values.points)
                if kind_a == fx.POSE:
                    dp[var] = delta
                else:
                    dl[var] = delta
                return f.linearize(values.retract(dp, dl))[0][n]

            size = d if kind_a == fx.POSE else values.points.shape[1]
            num = numerical_jacobian(residual, np.zeros(size), eps=1e-6)
            np.testing.assert_allclose(J[a][n], num, atol=1e-6, rtol=1e-5)


def test_between3d_error_is_the_rotation_vector_as_gtsam_reads_g2o():
    # a pure rotation error of angle a about z: e = [0, 0, 0, 0, 0, a] (g2o's own error would hold sin(a / 2))
    a = 0.3
    Ti = np.eye(4)[None]
    Tj = se3.exp(np.array([[0, 0, 0, 0, 0, a]]))
    f = fx.Between3D(np.array([[0, 1]]), np.eye(4)[None], np.eye(6)[None])
    e, _ = f.linearize(fx.Values(np.concatenate([Ti, Tj])))
    np.testing.assert_allclose(e[0], [0, 0, 0, 0, 0, a], atol=1e-15)


def test_kernels_closed_forms():
    s = np.array([0.25, 1.0, 9.0])
    h = Kernel("huber", 1.0)
    np.testing.assert_allclose(h.rho(s), [0.25, 1.0, 2 * 3 - 1])
    np.testing.assert_allclose(h.weight(s), [1.0, 1.0, 1 / 3])
    c = Kernel("cauchy", 2.0)
    np.testing.assert_allclose(c.rho(s), 4 * np.log(1 + s / 4))
    # the weight is the derivative of rho
    eps = 1e-6
    for k in (h, c):
        np.testing.assert_allclose(k.weight(s), (k.rho(s + eps) - k.rho(s - eps)) / (2 * eps), rtol=1e-6)
    with pytest.raises(InputError, match="kernel"):
        Kernel("tukey", 1.0)
    with pytest.raises(InputError, match="scale"):
        Kernel("huber", -1.0)


def test_batch_rejects_bad_shapes():
    with pytest.raises(InputError, match="keys"):
        fx.batch(fx.Between2D, np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3, 3)))
    with pytest.raises(InputError, match="symmetric"):
        fx.batch(fx.Between2D, np.zeros((1, 2)), np.zeros((1, 3)), np.triu(np.ones((3, 3)))[None])


def _loop_graph(rng, dim, n=30):
    """A noise-free graph: a random walk with every pose also tied to the one 5 back; exact measurements."""
    if dim == 2:
        steps = np.column_stack(
            [rng.uniform(0.5, 1.5, n - 1), rng.normal(0, 0.2, n - 1), rng.uniform(-2, 2, n - 1)]
        )
        poses = [np.zeros(3)]
        for s in steps:
            x, y, t = poses[-1]
            c, si = np.cos(t), np.sin(t)
            poses.append(
                np.array(
                    [x + c * s[0] - si * s[1], y + si * s[0] + c * s[1], np.angle(np.exp(1j * (t + s[2])))]
                )
            )
        poses = np.array(poses)
        rel = lambda a, b: np.array(
            [
                *(np.array([[np.cos(a[2]), np.sin(a[2])], [-np.sin(a[2]), np.cos(a[2])]]) @ (b[:2] - a[:2])),
                np.angle(np.exp(1j * (b[2] - a[2]))),
            ]
        )  # noqa: E731
    else:
        poses = np.cumsum(
            np.column_stack([rng.uniform(0.5, 1.5, (n, 3)), rng.normal(0, 1.0, (n, 3))]), axis=0
        )
        poses = se3.exp(poses)
        poses = se3.inverse(poses[0])[None] @ poses
        rel = se3.relative  # noqa: E731
    edges = np.array([(k, k + 1) for k in range(n - 1)] + [(k, k + 5) for k in range(n - 5)])
    z = np.array([rel(poses[i], poses[j]) for i, j in edges])
    info = np.tile(np.eye(3 if dim == 2 else 6), (len(edges), 1, 1))
    return poses, edges, z, info


@pytest.mark.parametrize("dim", [2, 3])
def test_initializations_recover_exact_graphs(dim):
    rng = np.random.default_rng(3)
    poses, edges, z, info = _loop_graph(rng, dim)
    n = len(poses)
    tree = spanning_tree(n, edges, z)
    np.testing.assert_allclose(tree, poses, atol=1e-9)
    best = lago(n, edges, z, info) if dim == 2 else chordal(n, edges, z, info)
    np.testing.assert_allclose(best, poses, atol=1e-9)


def test_disconnected_graph_is_an_error():
    z = np.zeros((1, 3))
    with pytest.raises(InputError, match="not connected"):
        spanning_tree(3, np.array([[0, 1]]), z)


def test_position_fixes_anchor_a_drifting_odometry_chain():
    from locmap.slam.graph.solver import optimize

    # straight-line odometry of 1.1 m steps against position fixes 1.0 m apart: y and theta stay 0, and x is
    # the linear least-squares solution of sum (x_j - x_i - 1.1)^2 + w sum (x_i - i)^2, solved here directly
    n, w = 6, 100.0
    z_odo = np.tile([1.1, 0.0, 0.0], (n - 1, 1))
    pairs = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    odo = fx.Between2D(pairs, z_odo, np.tile(np.eye(3), (n - 1, 1, 1)))
    fixes = np.column_stack([np.arange(n, dtype=float), np.zeros(n)])
    gps = fx.Position2D(np.arange(n)[:, None], fixes, np.tile(w * np.eye(2), (n, 1, 1)))
    start = fx.Values(np.column_stack([1.1 * np.arange(n), np.zeros(n), np.zeros(n)]))
    solution = optimize([odo, gps], start, fixed=())
    D = np.zeros((n - 1, n))
    D[np.arange(n - 1), pairs[:, 0]], D[np.arange(n - 1), pairs[:, 1]] = -1.0, 1.0
    x = np.linalg.solve(D.T @ D + w * np.eye(n), D.T @ np.full(n - 1, 1.1) + w * fixes[:, 0])
    np.testing.assert_allclose(solution.values.poses[:, 0], x, atol=1e-6)
    np.testing.assert_allclose(solution.values.poses[:, 1:], 0.0, atol=1e-9)
