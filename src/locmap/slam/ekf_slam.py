"""EKF-SLAM over the augmented state (12.33) of the robot pose and point landmarks, in O(n^2) per update.

The state is ``x = [x_r, y_r, theta, l_1x, l_1y, ..., l_Mx, l_My]`` (world frame, m and rad), n = 3 + 2M, with
covariance P. The landmarks are static, so the linearized model (12.36)-(12.38) has F = blockdiag(F_r, I) and
G = [G_r; 0]: the prediction (12.39) changes only the pose block P_rr = F_r P_rr F_r^T + G_r U G_r^T and the
cross-covariances P_rm = F_r P_rm, O(n). A range-bearing reading of landmark j has a Jacobian that is zero
except on the pose and on landmark j, so S, the gain and P - K S K^T cost O(n^2) with no n x n product or
inversion. A new landmark comes from the inverse model l = g(x_r, z) with the cross-covariances
P_l. = G_x P_r. and P_ll = G_x P_rr G_x^T + G_z R G_z^T (``RangeBearing.inverse_jacobians``).

Data association: known (a label per reading, e.g. a barcode) or unknown, by gated nearest neighbour on the
Mahalanobis distance with one reading per landmark per scan (greedy, closest pairs first), or JCBB; both from
``locmap.estimation.association``, fed with this module's block-structured d2 and joint NIS. A reading
farther than the ``new_gate`` quantile from every landmark starts a new one; one between the gates is
discarded as ambiguous. A tentative landmark (fewer than ``confirm`` associations) that was predicted
visible and missed ``max_misses`` times, or is still tentative ``patience`` scans after it started, is
removed as spurious.

``sensor`` is a point sensor with ``h(x, l)``, ``jacobians(x, l) -> (H_x, H_l)``, ``residual``, ``inverse``
and ``inverse_jacobians`` (``locmap.models.sensors.RangeBearing``); ``model`` a motion model with ``f(x, u)``
and ``jacobians(x, u) -> (F, G)`` (``locmap.models.motion``, ``locmap.models.drives``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_covariance, as_vector
from ..errors import InputError
from ..estimation import partitioned
from ..estimation.association import jcbb, nearest_neighbour
from ..estimation.gating import chi2_threshold
from ..estimation.gaussian import Gaussian, UpdateInfo
from ..geometry.angles import wrap
from ..models.motion import wrap_heading

__all__ = ["Association", "EkfSlam", "LandmarkReading", "POSE"]

POSE = 3
_POSE = slice(0, POSE)


@dataclass(frozen=True)
class Association:
    """What one scan's data association decided: per reading, the landmark slot it updated (-1: none),
    whether it started a new landmark, and the squared Mahalanobis distance to its nearest landmark (inf
    when the map was empty); ``removed`` counts the spurious landmarks pruned after the scan."""

    slots: np.ndarray
    new: np.ndarray
    d2: np.ndarray
    removed: int

    @property
    def matched(self) -> int:
        return int(np.count_nonzero((self.slots >= 0) & ~self.new))

    @property
    def discarded(self) -> int:
        return int(np.count_nonzero(self.slots < 0))


class EkfSlam:
    """An EKF-SLAM belief that grows with its map; see the module docstring for the state and costs.

    ``pose`` [x, y, theta] and ``pose_cov`` (3, 3) start it; ``R`` (2, 2) is the reading noise. Storage is
    preallocated and doubled as landmarks arrive, so that an update works in place.
    """

    def __init__(self, pose, pose_cov, sensor, R, capacity: int = 32):
        pose = as_vector(pose, "pose", POSE)
        self.sensor = sensor
        self.R = as_covariance(R, "R", 2)
        size = POSE + 2 * max(int(capacity), 1)
        self._x = np.zeros(size)
        self._P = np.zeros((size, size))
        self._x[:POSE] = pose
        self._x[2] = wrap(pose[2])
        self._P[:POSE, :POSE] = as_covariance(pose_cov, "pose_cov", POSE)
        self.n = POSE
        self.labels = np.empty(0, dtype=np.int64)  # external id of each landmark slot (-1: unknown)
        self.hits = np.empty(0, dtype=np.int64)  # associations of each landmark (its first sighting included)
        self.misses = np.empty(0, dtype=np.int64)  # scans that predicted it visible but did not see it
        self.born = np.empty(0, dtype=np.int64)  # the scan (count of observe_unknown calls) that started it
        self.scans = 0
        self._slot_of: dict[int, int] = {}

    # --- views ----------------------------------------------------------------------------------------------

    @property
    def size(self) -> int:
        """Number of landmarks M."""
        return (self.n - POSE) // 2

    @property
    def mean(self) -> np.ndarray:
        """The state (n,) (a view: do not modify)."""
        return self._x[: self.n]

    @property
    def cov(self) -> np.ndarray:
        """The covariance (n, n) (a view: do not modify)."""
        return self._P[: self.n, : self.n]

    @property
    def pose(self) -> np.ndarray:
        return self._x[:POSE].copy()

    @property
    def pose_cov(self) -> np.ndarray:
        return self._P[:POSE, :POSE].copy()

    @property
    def landmarks(self) -> np.ndarray:
        """Landmark positions (M, 2) [m], world frame."""
        return self._x[POSE : self.n].reshape(-1, 2).copy()

    @property
    def landmark_covs(self) -> np.ndarray:
        """Marginal landmark covariances (M, 2, 2) [m^2]."""
        m = self.size
        blocks = self._P[POSE : self.n, POSE : self.n].reshape(m, 2, m, 2)
        idx = np.arange(m)
        return blocks[idx, :, idx, :].copy()

    def belief(self) -> Gaussian:
        """The whole belief as a Gaussian (copies)."""
        return Gaussian._trusted(self.mean.copy(), self.cov.copy())

    def slot(self, label: int) -> int:
        """The slot of the landmark with external id ``label``, -1 if it is not in the map."""
        return self._slot_of.get(int(label), -1)

    # --- prediction -----------------------------------------------------------------------------------------

    def predict(self, model, u, u_cov=None, Q=None) -> None:
        """Move the pose through ``model.f(pose, u)`` (12.34a); (12.39) on the pose block and its cross terms.

        P_rr = F P_rr F^T + G U G^T + Q, P_rm = F P_rm: O(n), the landmark block untouched.
        """
        n = self.n
        partitioned.predict(self._x[:n], self._P[:n, :n], _POSE, model, u, u_cov, Q)

    # --- updates --------------------------------------------------------------------------------------------

    def update(self, slot: int, z, gate: float | None = None) -> UpdateInfo:
        """Correct with reading ``z`` [r, b] of landmark ``slot``, in O(n^2); returns the diagnostics.

        H is [H_r, 0, ..., H_l, ..., 0]: P H^T = P[:, (r, l)] [H_r, H_l]^T (n, 2), S = H P H^T + R,
        K = P H^T S^-1, x += K nu, P -= K S K^T (as W W^T with W = P H^T L^-T, S = L L^T, symmetric by
        construction): ``locmap.estimation.partitioned.update``. With ``gate`` a reading whose NIS lies
        outside the chi-square quantile is rejected.
        """
        n, l0 = self.n, POSE + 2 * slot
        idx = np.array([0, 1, 2, l0, l0 + 1])
        return partitioned.update(
            self._x[:n], self._P[:n, :n], idx, z, LandmarkReading(self.sensor), self.R, gate, wrap_heading
        )

    def add_landmark(self, z, label: int = -1) -> int:
        """Start a landmark at the inverse model l = g(x_r, z) with its cross-covariances; its slot.

        P_ll = G_x P_rr G_x^T + G_z R G_z^T and P_l: = G_x P_r: (G_x = dg/dx_r, G_z = dg/dz), O(n).
        """
        z = np.asarray(z, dtype=float)
        self._reserve(self.n + 2)
        n = self.n
        x, P = self._x, self._P
        G_x, G_z = self.sensor.inverse_jacobians(x[:POSE], z)
        row = G_x.dot(P[:POSE, :n])
        x[n : n + 2] = self.sensor.inverse(x[:POSE], z)
        P[n : n + 2, :n] = row
        P[:n, n : n + 2] = row.T
        Pll = row[:, :POSE].dot(G_x.T) + G_z.dot(self.R).dot(G_z.T)
        P[n : n + 2, n : n + 2] = 0.5 * (Pll + Pll.T)
        self.n = n + 2
        slot = self.size - 1
        self.labels = np.append(self.labels, int(label))
        self.hits = np.append(self.hits, 1)
        self.misses = np.append(self.misses, 0)
        self.born = np.append(self.born, self.scans)
        if label >= 0:
            self._slot_of[int(label)] = slot
        return slot

    def remove_landmarks(self, slots) -> None:
        """Drop landmarks ``slots`` (their rows and columns), O(n^2)."""
        slots = np.unique(np.asarray(slots, dtype=np.int64))
        if slots.size == 0:
            return
        keep = np.ones(self.n, dtype=bool)
        for s in slots:
            keep[POSE + 2 * s : POSE + 2 * s + 2] = False
        idx = np.flatnonzero(keep)
        m = idx.size
        self._x[:m] = self._x[idx]
        self._P[:m, :m] = self._P[np.ix_(idx, idx)]
        self.n = m
        alive = np.ones(len(self.labels), dtype=bool)
        alive[slots] = False
        self.labels, self.hits = self.labels[alive], self.hits[alive]
        self.misses, self.born = self.misses[alive], self.born[alive]
        self._slot_of = {int(lab): i for i, lab in enumerate(self.labels) if lab >= 0}

    def observe_known(self, labels, Z, gate: float | None = None) -> tuple[int, int, int]:
        """Readings ``Z`` (k, 2) of landmarks with external ids ``labels`` (k,): update the known ones, start
        the others; a negative label (unidentified) is skipped. Returns (updated, started, gated out)."""
        Z = np.asarray(Z, dtype=float).reshape(-1, 2)
        used = started = rejected = 0
        for label, z in zip(np.asarray(labels).ravel(), Z, strict=True):
            if label < 0:
                continue
            slot = self.slot(label)
            if slot < 0:
                self.add_landmark(z, int(label))
                started += 1
                continue
            if self.update(slot, z, gate).accepted:
                self.hits[slot] += 1
                used += 1
            else:
                rejected += 1
        return used, started, rejected

    def mahalanobis(self, Z) -> np.ndarray:
        """Squared Mahalanobis distances (k, M) of readings ``Z`` (k, 2) to each landmark's prediction, O(kM).

        S_j = H_r P_rr H_r^T + H_r P_rj H_l^T + H_l P_jr H_r^T + H_l P_jj H_l^T + R for landmark j.
        """
        Z = np.asarray(Z, dtype=float).reshape(-1, 2)
        m = self.size
        if m == 0:
            return np.empty((len(Z), 0))
        zhat, S = self._predicted_readings()
        nu = self.sensor.residual(Z[:, None, :], zhat[None, :, :])
        return _quadratic_2x2(nu, S)

    def observe_unknown(
        self,
        Z,
        gate: float = 0.99,
        new_gate: float = 0.9999,
        confirm: int = 3,
        max_misses: int = 3,
        patience: int = 20,
        max_range: float = np.inf,
        fov: float = 2.0 * np.pi,
        method: str = "nn",
    ) -> Association:
        """One scan of unidentified readings ``Z`` (k, 2): data association, new landmarks, pruning.

        ``method="nn"``: pairs (reading, landmark) inside the ``gate`` chi-square quantile are taken closest
        first, each reading and landmark once; ``"jcbb"``: the largest jointly compatible set
        (``joint_compatibility``). The pairs update in turn. A reading outside ``new_gate`` of every landmark
        starts one. Landmarks predicted inside ``max_range`` [m] and the field of view ``fov`` [rad] but not
        matched count a miss; tentative ones (hits < ``confirm``) with ``max_misses`` misses, or older than
        ``patience`` scans, are removed.
        """
        if method not in ("nn", "jcbb"):
            raise InputError(f"method must be 'nn' or 'jcbb', got {method!r}")
        self.scans += 1
        Z = np.asarray(Z, dtype=float).reshape(-1, 2)
        k, m = len(Z), self.size
        d2 = self.mahalanobis(Z)
        nearest = d2.min(axis=1) if m else np.full(k, np.inf)
        slots = np.full(k, -1, dtype=np.int64)
        new = np.zeros(k, dtype=bool)
        if m:
            taken = np.zeros(m, dtype=bool)
            if method == "jcbb":
                slots = self.joint_compatibility(Z, gate, d2)
            else:
                slots = nearest_neighbour(d2, gate, 2)
            taken[slots[slots >= 0]] = True
            visible = self._visible(max_range, fov) & ~taken
            self.misses[visible] += 1
        for i in np.flatnonzero(slots >= 0):
            if self.update(int(slots[i]), Z[i]).accepted:
                self.hits[slots[i]] += 1
        stale = (self.misses >= max_misses) | (self.scans - self.born >= patience)
        spurious = np.flatnonzero((self.hits < confirm) & stale)
        if spurious.size:
            renumber = np.cumsum(np.isin(np.arange(m), spurious, invert=True)) - 1
            matched = slots >= 0
            dead = np.isin(slots, spurious)
            slots[matched] = renumber[slots[matched]]
            slots[dead] = -1
            self.remove_landmarks(spurious)
        for i in np.flatnonzero(nearest > chi2_threshold(new_gate, 2)):
            slots[i] = self.add_landmark(Z[i])
            new[i] = True
        return Association(slots, new, nearest, int(spurious.size))

    def joint_compatibility(self, Z, gate: float = 0.99, d2=None, max_nodes: int = 20000) -> np.ndarray:
        """JCBB (Neira and Tardos, 2001): the slot of each reading (k,) (-1: none) in the hypothesis with the
        most pairings whose joint NIS nu^T S^-1 nu lies inside the ``gate`` quantile of chi-square with 2p dof
        (ties: the smallest joint NIS). Depth-first branch and bound over individually gated candidates, at
        most ``max_nodes`` joint tests (then the best found). The joint S is built from the pose and landmark
        blocks of P, (2p, 2p).
        """
        Z = np.asarray(Z, dtype=float).reshape(-1, 2)
        d2 = self.mahalanobis(Z) if d2 is None else d2
        return jcbb(d2, lambda pairs: self._joint_nis(Z, pairs), gate, 2, max_nodes)

    def _joint_nis(self, Z, pairs) -> float:
        """Joint NIS of readings Z[i] paired with landmarks j for (i, j) in ``pairs``."""
        rows = np.array([i for i, _ in pairs])
        js = np.array([j for _, j in pairs])
        x, P = self._x, self._P
        L = x[POSE : self.n].reshape(-1, 2)[js]
        H_r, H_l = self.sensor.jacobians(x[:POSE], L)  # (p, 2, 3), (p, 2, 2)
        nu = self.sensor.residual(Z[rows], self.sensor.h(x[:POSE], L)).ravel()
        li = POSE + 2 * js[:, None] + np.arange(2)  # (p, 2) state indices of each landmark
        P_rl = P[:POSE][:, li]  # (3, p, 2)
        P_ll = P[li[:, None, :, None], li[None, :, None, :]]  # (p, p, 2, 2)
        A = np.einsum("aij,jk,blk->aibl", H_r, P[:POSE, :POSE], H_r)
        B = np.einsum("aij,jbk,blk->aibl", H_r, P_rl, H_l)
        D = np.einsum("aij,abjk,blk->aibl", H_l, P_ll, H_l)
        p = len(pairs)
        S = (A + B + B.transpose(2, 3, 0, 1) + D).reshape(2 * p, 2 * p) + np.kron(np.eye(p), self.R)
        return float(nu @ np.linalg.solve(S, nu))

    # --- helpers --------------------------------------------------------------------------------------------

    def _predicted_readings(self) -> tuple[np.ndarray, np.ndarray]:
        """Predicted readings (M, 2) of every landmark and their innovation covariances S_j (M, 2, 2)."""
        m, n = self.size, self.n
        x, P = self._x, self._P
        L = x[POSE:n].reshape(m, 2)
        zhat = self.sensor.h(x[:POSE], L)
        H_r, H_l = self.sensor.jacobians(x[:POSE], L)
        Prl = P[:POSE, POSE:n].reshape(POSE, m, 2).transpose(1, 0, 2)  # (M, 3, 2)
        idx = np.arange(m)
        Pll = P[POSE:n, POSE:n].reshape(m, 2, m, 2)[idx, :, idx, :]  # (M, 2, 2)
        A = H_r @ P[:POSE, :POSE] @ H_r.transpose(0, 2, 1)
        B = H_r @ Prl @ H_l.transpose(0, 2, 1)
        C = H_l @ Pll @ H_l.transpose(0, 2, 1)
        return zhat, A + B + B.transpose(0, 2, 1) + C + self.R

    def _visible(self, max_range: float, fov: float) -> np.ndarray:
        m = self.size
        if m == 0:
            return np.zeros(0, dtype=bool)
        zhat = self.sensor.h(self._x[:POSE], self._x[POSE : self.n].reshape(m, 2))
        return (zhat[:, 0] <= max_range) & (np.abs(zhat[:, 1]) <= 0.5 * fov)

    def _reserve(self, size: int) -> None:
        if size <= self._x.shape[0]:
            return
        cap = max(size, 2 * self._x.shape[0])
        x, P = np.zeros(cap), np.zeros((cap, cap))
        x[: self.n] = self._x[: self.n]
        P[: self.n, : self.n] = self._P[: self.n, : self.n]
        self._x, self._P = x, P


@dataclass(frozen=True)
class LandmarkReading:
    """A point sensor's reading of a landmark as a model of the five states [x_r, y_r, theta, l_x, l_y] it
    depends on: h = sensor.h(pose, l), H = [H_r, H_l] (``locmap.estimation.partitioned``)."""

    sensor: object

    def h(self, s) -> np.ndarray:
        return self.sensor.h(s[:POSE], s[POSE:])

    def jacobian(self, s) -> np.ndarray:
        return np.hstack(self.sensor.jacobians(s[:POSE], s[POSE:]))

    def residual(self, z, zhat) -> np.ndarray:
        return self.sensor.residual(z, zhat)


def _quadratic_2x2(nu: np.ndarray, S: np.ndarray) -> np.ndarray:
    """nu^T S^-1 nu for innovations (..., M, 2) and covariances (M, 2, 2), in closed form."""
    a, b, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    det = a * d - b * b
    x, y = nu[..., 0], nu[..., 1]
    return (d * x * x - 2.0 * b * x * y + a * y * y) / det
