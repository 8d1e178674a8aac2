"""Place recognition for 2-D laser scans: a Scan Context descriptor, a ring-key k-d tree for candidates, and
geometric verification by ICP; precision and recall against reference poses.

**Descriptor** (Kim and Kim, "Scan Context", IROS 2018, for a planar scan). The points (N, 2) [m] of a scan,
or of a few scans stitched in its frame, fall into a polar grid of ``rings`` annuli out to ``max_radius`` and
``sectors`` angular bins; a cell holds 1 where a point lies in it (the planar stand-in for Scan Context's
maximum height), 0 elsewhere. The *ring key* k_r = (1 / S) sum_s D[r, s] is invariant to the sensor's
rotation. Two descriptors are compared by the column-wise cosine distance, minimized over circular column
shifts s (Scan Context's eq. (5)-(6)):

    d(A, B) = min_s 1 - (1 / |C_s|) sum_{c in C_s} A_c . B_(c+s) / (|A_c| |B_(c+s)|),

C_s the columns non-empty in both; the best shift s gives the heading of A's frame in B's, s 2 pi / S.

**Search.** ``PlaceIndex`` keeps the descriptors in time order; a query takes the ``candidates`` nearest
ring keys (a ``cKDTree``, rebuilt as entries become old enough) among the entries at least ``min_gap`` [s]
older, and ranks them by d.

**Verification.** ``verify`` registers the query's points onto the candidate's by coarse-to-fine
point-to-line ICP (``registration.icp``) from the descriptor's heading, and accepts the match when at least
``min_fitness`` of the points lie within the final gate and their RMS distance is at most ``max_rmse``.

**Landmark constellations** (Victoria Park's trees). ``constellation_key`` is the rotation- and
translation-invariant histogram of the pairwise distances of a local set of landmarks (N, 2) [m], for a k-d
tree search like the ring key; ``match_constellations`` verifies a candidate by RANSAC over landmark pairs:
each pair of query points with a pair of candidate points of the same separation (within ``tolerance``)
gives a rigid transform (``geometry.kabsch.align_points``), and the one with the most landmarks within
``tolerance`` of a candidate landmark wins, refined on its inliers; a match needs ``min_inliers``.

**Scores** (``precision_recall``). A true pair is two scans within ``max_distance`` [m] and ``max_angle``
[rad] of each other in the reference poses and at least ``min_gap`` [s] apart. Precision is the fraction of
reported loops that are true pairs; recall is the fraction of query scans that have at least one earlier true
partner for which a true loop is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .._checks import as_points
from ..errors import GeometryError, InputError
from ..geometry import se2
from ..geometry.angles import wrap
from ..geometry.kabsch import align_points
from ..registration import icp

__all__ = [
    "Loop",
    "PlaceIndex",
    "Verification",
    "constellation_key",
    "descriptor_distance",
    "match_constellations",
    "precision_recall",
    "ring_key",
    "scan_context",
    "true_pairs",
    "verify",
]


def scan_context(points, rings: int = 20, sectors: int = 60, max_radius: float = 10.0) -> np.ndarray:
    """The binary polar grid (rings, sectors) of ``points`` (N, 2) [m] in the sensor frame: cell [r, s] is 1
    where a point lies at range in [r, r + 1) max_radius / rings and bearing in [s, s + 1) 2 pi / sectors
    from -pi; points beyond ``max_radius`` are left out."""
    p = as_points(points, "points", 2)
    if rings < 1 or sectors < 1 or not max_radius > 0:
        raise InputError(f"need rings, sectors >= 1 and max_radius > 0, got {rings}, {sectors}, {max_radius}")
    r = np.hypot(p[:, 0], p[:, 1])
    keep = r < max_radius
    ri = (r[keep] * (rings / max_radius)).astype(np.int64)
    si = np.floor((np.arctan2(p[keep, 1], p[keep, 0]) + np.pi) * (sectors / (2 * np.pi))).astype(np.int64)
    out = np.zeros((rings, sectors))
    out[ri, np.minimum(si, sectors - 1)] = 1.0
    return out


def ring_key(desc) -> np.ndarray:
    """The rotation-invariant ring key (rings,): each ring's mean over its sectors."""
    return np.asarray(desc, dtype=float).mean(axis=-1)


def descriptor_distance(a, b, max_shift: int | None = None) -> tuple[float, int]:
    """(d(A, B), s): the least column-wise cosine distance of ``a`` and ``b`` (rings, sectors) over the
    circular shifts |s| <= ``max_shift`` (all shifts by default) of B's columns, and the best shift; A's
    column c matches B's column c + s, so A's frame is rotated by s 2 pi / sectors in B's. Distance 1 when no
    shift has a column non-empty in both."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = a.shape[1]
    half = n // 2 if max_shift is None else min(int(max_shift), n // 2)
    shifts = np.arange(-half, half + 1) if 2 * half + 1 <= n else np.arange(n)
    na, nb = np.linalg.norm(a, axis=0), np.linalg.norm(b, axis=0)
    idx = (np.arange(n)[None, :] + shifts[:, None]) % n  # (shifts, columns): B's column for A's column c
    dots = np.einsum("rc,rsc->sc", a, b[:, idx])
    both = (na[None, :] > 0) & (nb[idx] > 0)
    cos = np.where(both, dots / np.where(both, na[None, :] * nb[idx], 1.0), 0.0)
    count = both.sum(axis=1)
    d = np.where(count > 0, 1.0 - cos.sum(axis=1) / np.maximum(count, 1), 1.0)
    best = int(np.argmin(d))
    return float(d[best]), int(shifts[best])


class PlaceIndex:
    """Descriptors in time order with a ring-key k-d tree over those old enough to be loop partners (see the
    module docstring)."""

    def __init__(self, min_gap: float = 30.0, candidates: int = 10, max_shift: int | None = None):
        if not min_gap >= 0 or candidates < 1:
            raise InputError(f"need min_gap >= 0 and candidates >= 1, got {min_gap}, {candidates}")
        self.min_gap, self.candidates, self.max_shift = float(min_gap), int(candidates), max_shift
        self.t: list[float] = []
        self.descriptors: list[np.ndarray] = []
        self._keys: list[np.ndarray] = []
        self._tree, self._in_tree = None, 0

    def add(self, t: float, desc) -> int:
        """Store the descriptor of a scan at time ``t`` [s] (times must not decrease); returns its index."""
        if self.t and t < self.t[-1]:
            raise InputError(f"place index times must not decrease: {t} after {self.t[-1]}")
        self.t.append(float(t))
        self.descriptors.append(np.asarray(desc, dtype=float))
        self._keys.append(ring_key(desc))
        return len(self.t) - 1

    def query(self, t: float, desc) -> list[tuple[int, float, int]]:
        """Candidates (index, distance, shift) for a scan at ``t`` among the entries at least ``min_gap``
        older, the nearest ring keys ranked by ``descriptor_distance``."""
        eligible = int(np.searchsorted(self.t, t - self.min_gap, side="right"))
        if eligible == 0:
            return []
        if self._tree is None or eligible > self._in_tree:
            self._tree, self._in_tree = cKDTree(np.array(self._keys[:eligible])), eligible
        k = min(self.candidates, self._in_tree)
        _, idx = self._tree.query(ring_key(desc), k=k)
        found = [int(i) for i in np.atleast_1d(idx) if i < eligible]
        ranked = [(i, *descriptor_distance(desc, self.descriptors[i], self.max_shift)) for i in found]
        return sorted(ranked, key=lambda c: c[1])


@dataclass(frozen=True)
class Verification:
    """An accepted ICP match: ``z`` [x, y, theta] the query's pose in the candidate's frame (T_cand_query),
    ``cov`` (3, 3) its covariance (left perturbation in the candidate's frame), ``fitness`` and ``rmse`` [m]
    at the final gate."""

    z: np.ndarray
    cov: np.ndarray
    fitness: float
    rmse: float


@dataclass(frozen=True)
class Loop:
    """A reported loop: query scan ``i``, earlier scan ``j``, the verified match of i in j's frame."""

    i: int
    j: int
    match: Verification


def verify(
    source,
    target,
    init=(0.0, 0.0, 0.0),
    *,
    max_distance: float = 1.0,
    stages: int = 3,
    min_fitness: float = 0.7,
    max_rmse: float = 0.1,
    max_iter: int = 30,
) -> Verification | None:
    """Register ``source`` (N, 2) onto ``target`` (M, 2) from ``init`` [x, y, theta] by point-to-line ICP
    whose gate starts at ``max_distance`` [m] and halves ``stages`` - 1 times; the Verification if the
    final fitness is at least ``min_fitness`` and the inlier RMS at most ``max_rmse`` [m], else None."""
    T = se2.to_matrix(np.asarray(init, dtype=float))
    gate, reg = float(max_distance), None
    try:
        for _ in range(max(int(stages), 1)):
            reg = icp(
                source, target, T, method="p2plane", max_distance=gate, max_iter=max_iter, loss="cauchy"
            )
            T, gate = reg.T, gate / 2.0
    except GeometryError:
        return None
    if reg.fitness < min_fitness or reg.inlier_rmse > max_rmse:
        return None
    return Verification(se2.from_matrix(reg.T), reg.cov, float(reg.fitness), float(reg.inlier_rmse))


def true_pairs(
    poses, t, max_distance: float = 2.0, max_angle: float = np.deg2rad(30.0), min_gap: float = 30.0
) -> np.ndarray:
    """The true loop pairs (K, 2) of reference ``poses`` (N, 3) at times ``t`` (N,): (i, j), j < i, within
    ``max_distance`` [m] and ``max_angle`` [rad] of each other and at least ``min_gap`` [s] apart."""
    poses = np.asarray(poses, dtype=float)
    t = np.asarray(t, dtype=float)
    if poses.ndim != 2 or poses.shape[1] != 3 or t.shape != (len(poses),):
        raise InputError(f"poses must be (N, 3) and t (N,), got {poses.shape} and {t.shape}")
    pairs = cKDTree(poses[:, :2]).query_pairs(max_distance, output_type="ndarray").reshape(-1, 2)
    j, i = np.sort(pairs, axis=1).T
    keep = (t[i] - t[j] >= min_gap) & (np.abs(wrap(poses[i, 2] - poses[j, 2])) <= max_angle)
    out = np.column_stack([i[keep], j[keep]])
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def precision_recall(loops, poses, t, **pair_options) -> dict:
    """Precision and recall of reported ``loops`` (K, 2) of (query i, earlier j) against the reference
    ``poses`` (N, 3) at ``t`` (N,) (module docstring; ``pair_options`` go to ``true_pairs``): ``precision``
    (None without loops), ``recall`` (None without queries that have a true partner), and the counts."""
    loops = np.asarray(loops, dtype=np.int64).reshape(-1, 2)
    truth = true_pairs(poses, t, **pair_options)
    n = len(poses)
    if len(loops) and (loops.min() < 0 or loops.max() >= n):
        raise InputError(f"loop indices must lie in [0, {n}), got {loops.min()}..{loops.max()}")
    code = np.sort(loops, axis=1)[:, ::-1] @ np.array([n, 1])
    hit = np.isin(code, truth @ np.array([n, 1]))
    queries = np.unique(truth[:, 0])
    found = np.intersect1d(queries, np.maximum(loops[hit, 0], loops[hit, 1]))
    return {
        "reported": len(loops),
        "true_reported": int(hit.sum()),
        "precision": float(hit.mean()) if len(loops) else None,
        "queries": len(queries),
        "queries_found": len(found),
        "recall": len(found) / len(queries) if len(queries) else None,
    }


def constellation_key(points, bins: int = 16, max_distance: float = 40.0) -> np.ndarray:
    """The normalized histogram (bins,) of the pairwise distances of landmarks ``points`` (N, 2) [m] up to
    ``max_distance``: invariant to the frame they are expressed in."""
    p = as_points(points, "points", 2)
    i, j = np.triu_indices(len(p), 1)
    h, _ = np.histogram(np.hypot(*(p[i] - p[j]).T), bins=bins, range=(0.0, max_distance))
    return h / max(1, h.sum())


def match_constellations(
    query, candidate, *, tolerance: float = 0.5, min_inliers: int = 4
) -> tuple[np.ndarray, int] | None:
    """The pose [x, y, theta] of the query's frame in the candidate's that maps the most ``query`` landmarks
    (N, 2) within ``tolerance`` [m] of ``candidate`` landmarks (M, 2) (module docstring), and the inlier
    count; None below ``min_inliers``."""
    q, c = as_points(query, "query", 2), as_points(candidate, "candidate", 2)
    if len(q) < 2 or len(c) < 2:
        return None
    tree = cKDTree(c)
    qi, qj = np.triu_indices(len(q), 1)
    ci, cj = np.triu_indices(len(c), 1)
    dq, dc = np.hypot(*(q[qi] - q[qj]).T), np.hypot(*(c[ci] - c[cj]).T)
    best, best_count = None, 0
    similar = (np.abs(dq[:, None] - dc[None, :]) < tolerance) & (dq[:, None] > 2.0 * tolerance)
    for a, b in np.argwhere(similar):
        for cc in ((ci[b], cj[b]), (cj[b], ci[b])):
            fit = align_points(q[[qi[a], qj[a]]], c[list(cc)])
            moved = q @ fit.R.T + fit.t
            count = int(np.sum(tree.query(moved, distance_upper_bound=tolerance)[0] < tolerance))
            if count > best_count:
                best, best_count = fit, count
    if best is None or best_count < min_inliers:
        return None
    moved = q @ best.R.T + best.t
    dist, idx = tree.query(moved, distance_upper_bound=tolerance)
    keep = dist < tolerance
    fit = align_points(q[keep], c[idx[keep]])
    return np.array([fit.t[0], fit.t[1], np.arctan2(fit.R[1, 0], fit.R[0, 0])]), int(keep.sum())
