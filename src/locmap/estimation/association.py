"""Data association for unidentified readings: gated nearest neighbour and joint compatibility (JCBB).

The k readings of one scan are to be paired with m candidate features (landmarks, targets), each reading
with at most one feature and each feature with at most one reading. A pair (i, j) is individually compatible
when its squared Mahalanobis distance d2[i, j] = nu_ij^T S_j^-1 nu_ij lies inside the chi-square gate with
``dof`` (the reading's dimension) degrees of freedom.

- ``nearest_neighbour``: the compatible pairs taken closest first (greedy one-to-one assignment).
- ``jcbb`` (Neira and Tardos, 2001): the largest set of pairs that is *jointly* compatible, its joint NIS
  nu^T S^-1 nu (nu the stacked innovations, S their joint covariance) inside the chi-square gate with
  ``dof * p`` degrees of freedom for p pairs; ties go to the smallest joint NIS. The readings share the
  state's error (a common pose error shifts them all alike), so S has off-diagonal blocks
  H_a P H_b^T: nearest neighbour, blind to them, can pair each reading with the wrong feature while the
  true hypothesis is the only one that one state error explains.

The functions know nothing of the model: they take d2 ``(k, m)`` and, for JCBB, a function giving the joint
NIS of a list of pairs. ``JointInnovation`` builds both from innovations, Jacobians, P and R; a model with
sparse Jacobians (EKF-SLAM) can pass its own joint NIS instead.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .gating import chi2_threshold

__all__ = ["JointInnovation", "Pairs", "jcbb", "nearest_neighbour"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


Pairs = Sequence[tuple[int, int]]


def nearest_neighbour(d2, gate: float = 0.99, dof: int = 2) -> np.ndarray:
    """Greedy one-to-one gated assignment: the feature of each reading ``(k,)``, -1 for none.

    Pairs with ``d2`` ``(k, m)`` inside the ``gate`` chi-square quantile (``dof`` degrees of freedom) are
    taken in increasing d2, skipping a reading or feature already taken.
    """
    d2 = _distances(d2)
    k, m = d2.shape
    slots = np.full(k, -1, dtype=np.int64)
    if m == 0:
        return slots
    taken = np.zeros(m, dtype=bool)
    order = np.argsort(d2, axis=None, kind="stable")
    for flat in order[: np.count_nonzero(d2 <= chi2_threshold(gate, dof))]:
        i, j = divmod(int(flat), m)
        if slots[i] < 0 and not taken[j]:
            slots[i], taken[j] = j, True
    return slots


def jcbb(
    d2,
    joint_nis: Callable[[Pairs], float],
    gate: float = 0.99,
    dof: int = 2,
    max_nodes: int = 20000,
) -> np.ndarray:
    """Joint compatibility branch and bound: the feature of each reading ``(k,)`` (-1: none).

    Depth-first over the readings in order; reading i tries its individually compatible features (``d2``
    ``(k, m)`` inside the ``gate`` quantile of chi-square with ``dof``) nearest first, then no pairing. A
    branch goes on only while ``joint_nis(pairs)`` of its pairs stays inside the gate with
    ``dof * len(pairs)`` degrees of freedom, and only while it can still reach the size of the best
    hypothesis found. The hypothesis with the most pairs wins, ties to the smallest joint NIS; after
    ``max_nodes`` joint tests the best found so far is returned.
    """
    d2 = _distances(d2)
    if not isinstance(max_nodes, int) or max_nodes < 1:
        raise InputError(f"max_nodes must be a positive integer, got {max_nodes!r}")
    k = d2.shape[0]
    g = chi2_threshold(gate, dof)
    cand = [np.flatnonzero(row <= g)[np.argsort(row[row <= g], kind="stable")] for row in d2]
    best: dict = {"pairs": [], "nis": np.inf}
    nodes = 0

    def search(i: int, pairs: list, used: frozenset) -> None:
        nonlocal nodes
        if i == k or nodes >= max_nodes:
            if len(pairs) > len(best["pairs"]) or (len(pairs) == len(best["pairs"]) and pairs):
                nis = joint_nis(pairs)
                if len(pairs) > len(best["pairs"]) or nis < best["nis"]:
                    best["pairs"], best["nis"] = list(pairs), nis
            return
        for j in cand[i]:
            j = int(j)
            if j in used or len(pairs) + (k - i) < len(best["pairs"]):
                continue
            nodes += 1
            trial = pairs + [(i, j)]
            if joint_nis(trial) <= chi2_threshold(gate, dof * len(trial)):
                search(i + 1, trial, used | {j})
        if len(pairs) + (k - i - 1) >= len(best["pairs"]):
            search(i + 1, pairs, used)

    search(0, [], frozenset())
    slots = np.full(k, -1, dtype=np.int64)
    for i, j in best["pairs"]:
        slots[i] = j
    return slots


@dataclass(frozen=True)
class JointInnovation:
    """Innovations of every (reading, feature) pair with the covariances JCBB needs, for a dense model.

    ``nu`` ``(k, m, d)``: z_i - h_j(x) (angles wrapped by the caller); ``H`` ``(m, d, n)``: dh_j/dx at the
    estimate; ``P`` ``(n, n)`` the state covariance; ``R`` ``(d, d)`` the reading noise. The innovation of
    pair (i, j) has covariance S_j = H_j P H_j^T + R; two pairs with features a != b are correlated by
    H_a P H_b^T through the shared state (readings' noises are independent).
    """

    nu: np.ndarray
    H: np.ndarray
    P: np.ndarray
    R: np.ndarray

    def __post_init__(self):
        nu, H = np.asarray(self.nu, dtype=float), np.asarray(self.H, dtype=float)
        P, R = np.asarray(self.P, dtype=float), np.asarray(self.R, dtype=float)
        if nu.ndim != 3:
            raise InputError(f"nu must have shape (k, m, d), got {nu.shape}")
        k, m, d = nu.shape
        if H.ndim != 3 or H.shape[:2] != (m, d):
            raise InputError(f"H must have shape ({m}, {d}, n), got {H.shape}")
        n = H.shape[2]
        if P.shape != (n, n):
            raise InputError(f"P must have shape ({n}, {n}), got {P.shape}")
        if R.shape != (d, d):
            raise InputError(f"R must have shape ({d}, {d}), got {R.shape}")
        if not (np.all(np.isfinite(nu)) and np.all(np.isfinite(H)) and np.all(np.isfinite(P))):
            raise InputError("nu, H and P must be finite")
        HP = np.einsum("aij,jk->aik", H, P)
        C = np.einsum("aik,blk->aibl", HP, H)  # (m, d, m, d): H_a P H_b^T
        for name, value in (("nu", nu), ("H", H), ("P", P), ("R", R), ("_C", C)):
            object.__setattr__(self, name, value)

    @property
    def S(self) -> np.ndarray:
        """Individual innovation covariances S_j ``(m, d, d)``."""
        m = self.H.shape[0]
        idx = np.arange(m)
        return self._C[idx, :, idx, :] + self.R

    def mahalanobis(self) -> np.ndarray:
        """Squared Mahalanobis distances d2 ``(k, m)`` of every pair."""
        if self.nu.shape[1] == 0:
            return np.empty(self.nu.shape[:2])
        return np.einsum("kmi,kmi->km", self.nu, np.linalg.solve(self.S[None], self.nu[..., None])[..., 0])

    def joint_nis(self, pairs: Pairs) -> float:
        """nu^T S^-1 nu of the stacked innovations of ``pairs`` [(reading, feature), ...]; S is (dp, dp)."""
        rows = np.fromiter((i for i, _ in pairs), dtype=np.int64)
        js = np.fromiter((j for _, j in pairs), dtype=np.int64)
        p, d = len(js), self.R.shape[0]
        nu = self.nu[rows, js].ravel()
        S = self._C[js][:, :, js].reshape(p * d, p * d) + np.kron(np.eye(p), self.R)
        return float(nu @ np.linalg.solve(S, nu))


def _distances(d2) -> np.ndarray:
    d2 = np.asarray(d2, dtype=float)
    if d2.ndim != 2:
        raise InputError(f"d2 must be a (readings, features) matrix, got shape {d2.shape}")
    if np.any(np.isnan(d2)) or np.any(d2 < 0):
        raise InputError("d2 must hold non-negative squared distances (no NaN)")
    return d2
