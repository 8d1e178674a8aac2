"""Initial guesses for pose graphs from their relative measurements alone.

- ``spanning_tree``: compose the measurements along a breadth-first spanning tree from the root (odometry
  initialization), in 2-D or 3-D.
- ``lago``: LAGO for planar graphs (Carlone et al., 2014): regularize every edge's measured angle by the
  multiple of 2 pi that agrees with the spanning tree, solve the linear least squares for the headings, then
  the linear least squares for the positions given those headings.
- ``chordal``: chordal relaxation for 3-D graphs (Martinec and Pajdla; Carlone et al., 2015): the rotations
  as unconstrained 3x3 matrices from the linear least squares R_j = R_i R_ij, projected onto SO(3) by SVD,
  then the positions from the linear least squares t_j - t_i = R_i t_ij.

``edges`` (E, 2) are vertex indices ``(i, j)``; ``measurements`` are T_i_j as planar poses (E, 3) or
transforms (E, 4, 4); the root keeps the identity pose. Edges are weighted by their information.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph

from ...errors import InputError
from ...geometry.angles import wrap
from .linear import spd_solve

__all__ = ["chordal", "lago", "spanning_tree"]


def spanning_tree(n: int, edges: np.ndarray, measurements: np.ndarray, root: int = 0) -> np.ndarray:
    """Poses (n, 3) or (n, 4, 4) composed along a breadth-first spanning tree from ``root``."""
    order, parent, edge, forward = _tree(n, edges, root)
    if measurements.ndim == 2:
        out = np.zeros((n, 3))
        m = measurements.tolist()
        p = out.tolist()
        for v in order[1:]:
            x, y, th = p[parent[v]]
            dx, dy, dth = m[edge[v]]
            if not forward[v]:  # the inverse of the measurement
                c, s = math.cos(dth), math.sin(dth)
                dx, dy, dth = -c * dx - s * dy, s * dx - c * dy, -dth
            c, s = math.cos(th), math.sin(th)
            p[v] = [x + c * dx - s * dy, y + s * dx + c * dy, th + dth]
        out = np.array(p)
        out[:, 2] = wrap(out[:, 2])
        return out
    out = np.tile(np.eye(4), (n, 1, 1))
    inv = _inverse_transforms(measurements)
    for v in order[1:]:
        out[v] = out[parent[v]] @ (measurements[edge[v]] if forward[v] else inv[edge[v]])
    return out


def lago(n: int, edges: np.ndarray, measurements: np.ndarray, information: np.ndarray, root: int = 0):
    """Planar poses (n, 3) by LAGO: headings, then positions, each from one sparse linear least squares."""
    tree = spanning_tree(n, edges, measurements, root)
    i, j = edges[:, 0], edges[:, 1]
    z = measurements[:, 2]
    # the 2 pi multiple that makes theta_j - theta_i - z agree with the tree's headings
    k = np.round((tree[j, 2] - tree[i, 2] - z) / (2 * np.pi))
    w = np.maximum(information[:, 2, 2], 1e-12)
    theta = _weighted_lsq(n, i, j, z + 2 * np.pi * k, w, root)
    theta[root] = 0.0
    c, s = np.cos(theta[i]), np.sin(theta[i])
    dxy = np.stack(
        [c * measurements[:, 0] - s * measurements[:, 1], s * measurements[:, 0] + c * measurements[:, 1]], 1
    )
    wt = np.maximum(0.5 * (information[:, 0, 0] + information[:, 1, 1]), 1e-12)
    x, y = _weighted_lsq(n, i, j, dxy, wt, root).T
    return np.stack([x, y, wrap(theta)], axis=1)


def chordal(n: int, edges: np.ndarray, measurements: np.ndarray, information: np.ndarray, root: int = 0):
    """3-D poses (n, 4, 4) by chordal relaxation of the rotations, then linear least squares positions.

    R_j = R_i R_ij is solved for all nine entries of every rotation with the root's rotation fixed to the
    identity, weighted by the square root of the mean rotation information. Row a of R_j = R_i R_ij reads
    x_j = R_ij^T x_i for x_v = R_v[a, :]^T, so the three rows share one 3(n - 1) normal matrix.
    """
    _tree(n, edges, root)  # connectivity check
    i, j = edges[:, 0], edges[:, 1]
    E = len(edges)
    RzT = np.swapaxes(measurements[:, :3, :3], 1, 2)
    w = np.sqrt(np.maximum(np.trace(information[:, 3:, 3:], axis1=1, axis2=2) / 3.0, 1e-12))
    free = np.ones(n, dtype=bool)
    free[root] = False
    col = np.cumsum(free) - 1
    m = int(free.sum())
    # residual rows 3e + r: w (x_j - R_ij^T x_i); a fixed x_root = e_a moves to the right-hand side B (3E, 3),
    # whose column a is row a's system
    r3 = 3 * np.arange(E)[:, None] + np.arange(3)
    rows, cols, vals = [], [], []
    fj, fi = free[j], free[i]
    rows.append(r3[fj].ravel())
    cols.append((3 * col[j][fj, None] + np.arange(3)).ravel())
    vals.append(np.repeat(w[fj], 3))
    rows.append(np.repeat(r3[fi], 3, axis=1).ravel())
    cols.append(np.tile(3 * col[i][fi, None] + np.arange(3), 3).ravel())
    vals.append((-w[fi, None, None] * RzT[fi]).ravel())
    A = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * E, 3 * m)
    )
    B = np.zeros((E, 3, 3))
    B[~fi] += w[~fi, None, None] * RzT[~fi]
    B[~fj] -= w[~fj, None, None] * np.eye(3)
    X = spd_solve((A.T @ A).tocsc(), A.T @ B.reshape(3 * E, 3))
    R = np.tile(np.eye(3), (n, 1, 1))
    R[free] = np.swapaxes(X.reshape(m, 3, 3), 1, 2)
    U, _, Vt = np.linalg.svd(R)
    D = np.ones((n, 3))
    D[:, 2] = np.sign(np.linalg.det(U @ Vt))
    R = (U * D[:, None, :]) @ Vt
    # positions: t_j - t_i = R_i t_ij, per axis, weighted by the translation information's trace
    d = np.einsum("nij,nj->ni", R[i], measurements[:, :3, 3])
    wt = np.maximum(np.trace(information[:, :3, :3], axis1=1, axis2=2) / 3.0, 1e-12)
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3] = R
    out[:, :3, 3] = _weighted_lsq(n, i, j, d, wt, root)
    return out


def _weighted_lsq(n, i, j, d, w, root):
    """x (n,) or (n, k) minimizing sum w (x_j - x_i - d)^2, d (E,) or (E, k), with x_root = 0 (a sparse
    graph Laplacian system, one factorization for all k columns)."""
    L = sp.coo_matrix(
        (np.concatenate([w, w, -w, -w]), (np.concatenate([i, j, i, j]), np.concatenate([i, j, j, i]))),
        shape=(n, n),
    ).tocsr()
    wd = w.reshape(-1, *([1] * (d.ndim - 1))) * d
    b = np.zeros((n, *d.shape[1:]))
    np.add.at(b, j, wd)
    np.subtract.at(b, i, wd)
    keep = np.flatnonzero(np.arange(n) != root)
    x = np.zeros_like(b)
    x[keep] = spd_solve(L[keep][:, keep], b[keep])
    return x


def _tree(n, edges, root):
    """BFS order, parent vertex, parent edge and its direction (True: parent is the edge's i) per vertex."""
    if n == 0:
        raise InputError("the graph has no vertices")
    # one edge per vertex pair (the first), so that the sparse matrix holds no duplicates to be summed
    lo, hi = np.minimum(edges[:, 0], edges[:, 1]), np.maximum(edges[:, 0], edges[:, 1])
    _, first = np.unique(lo * n + hi, return_index=True)
    first = first[lo[first] != hi[first]]
    i, j = edges[first, 0], edges[first, 1]
    ids = first + 1  # edge numbers + 1 as the entries, so that 0 stays "no edge"
    G = sp.csr_matrix(
        (np.concatenate([ids, -ids]), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(n, n)
    )
    order, pred = csgraph.breadth_first_order(abs(G).astype(bool), root, directed=True)
    if len(order) != n:
        raise InputError(
            f"the graph is not connected: {n - len(order)} vertices are unreachable from the root"
        )
    parent = pred
    # the edge used to reach each vertex: G[parent, v] (positive: edge parent -> v, negative: v -> parent)
    sel = order[1:]
    number = np.asarray(G[parent[sel], sel]).ravel()
    edge = np.zeros(n, dtype=np.int64)
    forward = np.ones(n, dtype=bool)
    edge[sel] = np.abs(number) - 1
    forward[sel] = number > 0
    return order.tolist(), parent.tolist(), edge.tolist(), forward.tolist()


def _inverse_transforms(T):
    out = np.tile(np.eye(4), (len(T), 1, 1))
    Rt = np.swapaxes(T[:, :3, :3], 1, 2)
    out[:, :3, :3] = Rt
    out[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, T[:, :3, 3])
    return out
