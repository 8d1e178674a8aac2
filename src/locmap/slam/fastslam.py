"""FastSLAM 1.0 and 2.0: particles of robot paths, each with its own map of independent 2x2 landmark EKFs.

The posterior p(x_1:k, m | z, u) factors into the path and, given the path, independent landmarks
(Rao-Blackwellization of (12.53)-(12.59)). Each particle holds a pose [x, y, theta] (world frame, m, rad) and
a map; the chapter's SIR steps are kept: sample (predict), weight (update), resample when the effective
sample size falls below ``resample_threshold`` times the particle count.

FastSLAM 1.0 samples the motion from the odometry noise and weights a reading by N(nu; 0, Q_l) with
Q_l = H_l Sigma_l H_l^T + R. FastSLAM 2.0 propagates each particle's pose mean and its motion covariance
Sigma_x = F Sigma_x F^T + G U G^T since the last scan; the readings of a scan condition that Gaussian in turn
(the proposal: K_x = Sigma_x H_x^T C^-1, C = H_x Sigma_x H_x^T + Q_l, weight N(nu; 0, C)), the landmarks
update at the conditioned mean, and the pose is drawn from the final proposal once per scan.

Maps share their landmarks: every landmark EKF lives once in a pool (means (K, 2), covariances (K, 2, 2)),
and a particle's map is a row of pool indices. Resampling copies index rows (one integer per landmark), never
an EKF; an update writes the new EKF into a fresh pool entry and repoints only that particle (copy on write),
so the entries its resampled siblings share stay intact. Unreferenced entries are compacted away.

Data association is per particle: known (a label per reading, one slot per label in every particle) or
gated nearest neighbour in each particle's own map; a reading outside ``new_gate`` of all of a particle's
landmarks starts one there (in the particle's first free slot), weighted by the constant
``new_log_likelihood``. Spurious landmarks are removed per particle as EKF-SLAM removes them: each slot counts
its associations (hits) and the scans that predicted it inside the sensor's range and field of view without
matching it (misses); a tentative landmark (fewer than ``confirm`` hits) with ``max_misses`` misses, or still
tentative ``patience`` scans after it started, is dropped from that particle's map. The counts are integer
rows beside the index rows, copied with them on resampling.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import as_covariance, as_points
from ..errors import InputError
from ..estimation.gating import chi2_threshold
from ..estimation.particles import systematic
from ..geometry.angles import wrap

__all__ = ["FastSlam", "LandmarkPool"]

_LOG_2PI = math.log(2.0 * math.pi)


class LandmarkPool:
    """Landmark EKFs, written once each: means (K, 2) [m] and covariances (K, 2, 2) [m^2]."""

    def __init__(self, capacity: int = 1024):
        self.mean = np.zeros((capacity, 2))
        self.cov = np.zeros((capacity, 2, 2))
        self.size = 0

    def add(self, mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
        """Store ``mean`` (k, 2), ``cov`` (k, 2, 2) as new entries; their indices (k,)."""
        k = len(mean)
        if self.size + k > len(self.mean):
            cap = max(2 * len(self.mean), self.size + k)
            self.mean = np.concatenate([self.mean, np.zeros((cap - len(self.mean), 2))])
            self.cov = np.concatenate([self.cov, np.zeros((cap - len(self.cov), 2, 2))])
        idx = np.arange(self.size, self.size + k)
        self.mean[idx], self.cov[idx] = mean, cov
        self.size += k
        return idx

    def compact(self, table: np.ndarray) -> np.ndarray:
        """Drop entries ``table`` does not reference; ``table`` renumbered (-1 stays -1)."""
        used = table >= 0
        live, inverse = np.unique(table[used], return_inverse=True)
        self.mean[: len(live)] = self.mean[live]
        self.cov[: len(live)] = self.cov[live]
        self.size = len(live)
        out = np.full_like(table, -1)
        out[used] = inverse
        return out


class FastSlam:
    """FastSLAM over ``poses`` (P, 3) start particles, a point ``sensor`` (``RangeBearing``) and noise R.

    ``version`` 1 or 2 (module docstring). Weights are kept as logs; ``resample`` acts only when the ESS
    is below ``resample_threshold`` * P. ``search_radius`` [m] bounds the unknown-association search.
    """

    def __init__(
        self,
        poses,
        sensor,
        R,
        version: int = 2,
        resample_threshold: float = 0.5,
        new_log_likelihood: float = -8.0,
        search_radius: float = 10.0,
    ):
        if version not in (1, 2):
            raise InputError(f"version must be 1 or 2, got {version!r}")
        if not 0.0 < resample_threshold <= 1.0:
            raise InputError(f"resample_threshold must lie in (0, 1], got {resample_threshold!r}")
        self.poses = as_points(poses, "poses", 3).copy()
        self.sensor = sensor
        self.R = as_covariance(R, "R", 2)
        self.version = version
        self.resample_threshold = float(resample_threshold)
        self.new_log_likelihood = float(new_log_likelihood)
        self.search_radius = float(search_radius)
        p = len(self.poses)
        self.log_w = np.zeros(p)
        self.motion_cov = np.zeros((p, 3, 3))  # FastSLAM 2.0: pose covariance since the last scan
        self.table = np.full((p, 8), -1, dtype=np.int64)  # pool index of each particle's landmark slots
        self.count = np.zeros(p, dtype=np.int64)
        self.hits = np.zeros((p, 8), dtype=np.int64)  # associations per slot, its first sighting included
        self.misses = np.zeros((p, 8), dtype=np.int64)  # scans that predicted the slot visible, unmatched
        self.born = np.zeros((p, 8), dtype=np.int64)  # the scan that started the slot
        self.scans = 0
        self.pool = LandmarkPool()
        self.labels: dict[int, int] = {}  # known association: label -> slot, the same in every particle
        self.resamplings = 0

    @property
    def size(self) -> int:
        return len(self.poses)

    @property
    def weights(self) -> np.ndarray:
        w = np.exp(self.log_w - self.log_w.max())
        return w / w.sum()

    @property
    def ess(self) -> float:
        w = self.weights
        return float(1.0 / np.sum(w * w))

    # --- sample --------------------------------------------------------------------------------------------

    def predict(self, model, u, U, rng: np.random.Generator) -> None:
        """Move every particle by ``model.f(x, u)``: 1.0 with u drawn from N(u, U) per particle, 2.0 with
        the mean u while accumulating Sigma_x = F Sigma_x F^T + G U G^T."""
        u = np.asarray(u, dtype=float)
        if self.version == 1:
            vals, vecs = np.linalg.eigh(np.asarray(U, dtype=float))
            root = vecs * np.sqrt(np.clip(vals, 0.0, None))  # U = root root^T, also for a singular U
            noisy = u + rng.standard_normal((self.size, len(u))) @ root.T
            self.poses = model.f(self.poses, noisy)
            return
        F, G = model.jacobians(self.poses, u)
        self.motion_cov = F @ self.motion_cov @ np.swapaxes(F, -1, -2) + G @ U @ np.swapaxes(G, -1, -2)
        self.poses = model.f(self.poses, u)

    # --- weight --------------------------------------------------------------------------------------------

    def observe_known(self, labels, Z, rng: np.random.Generator) -> int:
        """Readings ``Z`` (k, 2) of landmarks labelled ``labels`` (k,), negative labels (unidentified)
        skipped; returns how many were new."""
        Z = np.asarray(Z, dtype=float).reshape(-1, 2)
        new = 0
        mean, cov = self._proposal_start()
        everyone = np.arange(self.size)
        for label, z in zip(np.asarray(labels).ravel(), Z, strict=True):
            if label < 0:
                continue
            slot = self.labels.get(int(label))
            if slot is None:
                slot = self.labels[int(label)] = int(self.count.max())
                self._start(everyone, np.full(self.size, slot), z, mean)
                new += 1
            else:
                self._correct(everyone, np.full(self.size, slot), z, mean, cov)
        self._proposal_end(mean, cov, rng)
        return new

    def observe_unknown(
        self,
        Z,
        rng: np.random.Generator,
        gate: float = 0.99,
        new_gate: float = 0.9999,
        confirm: int = 3,
        max_misses: int = 3,
        patience: int = 20,
        max_range: float = np.inf,
        fov: float = 2.0 * np.pi,
    ) -> tuple[int, int, int]:
        """A scan of unlabelled readings ``Z`` (k, 2), associated per particle by gated nearest neighbour,
        then the spurious landmarks pruned (module docstring; ``max_range`` [m] and ``fov`` [rad] bound
        where a landmark is predicted visible).

        Returns (particle-readings associated, particle-readings that started a landmark, particle-landmarks
        removed).
        """
        Z = np.asarray(Z, dtype=float).reshape(-1, 2)
        g, g_new = chi2_threshold(gate, 2), chi2_threshold(new_gate, 2)
        self.scans += 1
        mean, cov = self._proposal_start()
        seen = np.zeros(self.table.shape, dtype=bool)  # slots matched or started by this scan
        everyone = np.arange(self.size)
        matched = started = 0
        for z in Z:
            d2 = self._distances(z, mean, cov)  # (P, M)
            j = np.argmin(d2, axis=1) if d2.shape[1] else np.zeros(self.size, dtype=np.int64)
            best = d2[everyone, j] if d2.shape[1] else np.full(self.size, np.inf)
            hit = np.flatnonzero(best <= g)
            fresh = np.flatnonzero(best > g_new)
            if hit.size:
                self._correct(hit, j[hit], z, mean, cov)
                self.hits[hit, j[hit]] += 1
                seen[hit, j[hit]] = True
            if fresh.size:
                slots = self._free_slots(fresh)
                self._start(fresh, slots, z, mean)
                seen = _widen(seen, self.table.shape[1], False)
                seen[fresh, slots] = True
            matched += hit.size
            started += fresh.size
        removed = self._prune(mean, seen, confirm, max_misses, patience, max_range, fov)
        self._proposal_end(mean, cov, rng)
        return matched, started, removed

    # --- resample ------------------------------------------------------------------------------------------

    def resample(self, rng: np.random.Generator) -> bool:
        """Systematic resampling when the ESS is below the threshold: index rows copied, never EKFs."""
        if self.ess >= self.resample_threshold * self.size:
            return False
        idx = systematic(self.weights, rng)
        self.poses = self.poses[idx]
        self.motion_cov = self.motion_cov[idx]
        self.table = self.table[idx]
        self.count = self.count[idx]
        self.hits, self.misses, self.born = self.hits[idx], self.misses[idx], self.born[idx]
        self.log_w = np.zeros(self.size)
        self.resamplings += 1
        self._tidy()
        return True

    # --- estimates -----------------------------------------------------------------------------------------

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """Weighted pose mean (3,) (heading on the circle) and covariance (3, 3), with Sigma_x for 2.0."""
        w = self.weights
        x = self.poses
        th = math.atan2(float(w @ np.sin(x[:, 2])), float(w @ np.cos(x[:, 2])))
        mean = np.array([w @ x[:, 0], w @ x[:, 1], th])
        d = x - mean
        d[:, 2] = wrap(d[:, 2])
        cov = (w[:, None] * d).T @ d + np.einsum("p,pij->ij", w, self.motion_cov)
        return mean, 0.5 * (cov + cov.T) + 1e-12 * np.eye(3)

    def best_map(self, confirm: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(slots (M,), means (M, 2), covariances (M, 2, 2)) of the heaviest particle's map, its landmarks
        with at least ``confirm`` hits."""
        p = int(np.argmax(self.log_w))
        idx = self.table[p, : self.count[p]]
        slots = np.flatnonzero((idx >= 0) & (self.hits[p, : self.count[p]] >= confirm))
        return slots, self.pool.mean[idx[slots]].copy(), self.pool.cov[idx[slots]].copy()

    # --- helpers -------------------------------------------------------------------------------------------

    def _tidy(self) -> None:
        """Compact the pool once most of its entries are no longer referenced."""
        if self.pool.size > 4 * max(int(self.count.sum()), 256):
            self.table = self.pool.compact(self.table)

    def _free_slots(self, ps) -> np.ndarray:
        """Each particle's first empty slot (a pruned landmark's), else the one after its last."""
        m = int(self.count[ps].max())
        if m == 0:
            return self.count[ps].copy()
        free = self.table[ps, :m] < 0
        free &= np.arange(m) < self.count[ps][:, None]
        return np.where(free.any(axis=1), np.argmax(free, axis=1), self.count[ps])

    def _prune(self, mean, seen, confirm, max_misses, patience, max_range, fov) -> int:
        """Count misses of the unmatched slots predicted visible from ``mean`` (P, 3); drop the spurious."""
        m = int(self.count.max())
        idx = self.table[:, :m]
        live = idx >= 0
        if not live.any():
            return 0
        zhat = self.sensor.h(mean[:, None, :], self.pool.mean[np.where(live, idx, 0)])  # (P, M, 2)
        visible = live & (zhat[..., 0] <= max_range) & (np.abs(zhat[..., 1]) <= 0.5 * fov)
        self.misses[:, :m] += visible & ~seen[:, :m]
        stale = (self.misses[:, :m] >= max_misses) | (self.scans - self.born[:, :m] >= patience)
        spurious = live & (self.hits[:, :m] < confirm) & stale
        self.table[:, :m][spurious] = -1
        return int(np.count_nonzero(spurious))

    def _proposal_start(self):
        """The per-particle pose Gaussian the readings condition: (poses, Sigma_x) copies."""
        return self.poses.copy(), self.motion_cov.copy()

    def _proposal_end(self, mean, cov, rng) -> None:
        """2.0: draw each pose from its conditioned proposal and restart Sigma_x; 1.0: nothing to do."""
        self._tidy()
        if self.version == 1:
            return
        vals, vecs = np.linalg.eigh(0.5 * (cov + np.swapaxes(cov, -1, -2)))
        root = vecs * np.sqrt(np.clip(vals, 0.0, None))[:, None, :]
        x = mean + np.einsum("pij,pj->pi", root, rng.standard_normal((self.size, 3)))
        x[:, 2] = wrap(x[:, 2])
        self.poses = x
        self.motion_cov = np.zeros_like(self.motion_cov)

    def _distances(self, z, mean, cov) -> np.ndarray:
        """Squared Mahalanobis distances (P, M) of reading ``z`` to each particle's landmarks (inf: none).

        Only landmarks within ``search_radius`` [m] of where the reading places a landmark get the full
        test; the others are set to inf (far outside any gate unless covariances are metres wide).
        """
        m = int(self.count.max())
        out = np.full((self.size, m), np.inf)
        if m == 0:
            return out
        idx = self.table[:, :m]
        guess = self.sensor.inverse(mean, np.broadcast_to(z, (self.size, 2)))  # (P, 2)
        near = idx >= 0
        d = self.pool.mean[np.where(near, idx, 0)] - guess[:, None, :]
        near &= np.einsum("pmi,pmi->pm", d, d) <= self.search_radius**2
        ps, js = np.nonzero(near)
        if ps.size == 0:
            return out
        k = idx[ps, js]
        mu, S_l = self.pool.mean[k], self.pool.cov[k]
        x = mean[ps]
        H_x, H_l = self.sensor.jacobians(x, mu)
        C = H_l @ S_l @ np.swapaxes(H_l, -1, -2) + self.R
        if self.version == 2:
            C = C + H_x @ cov[ps] @ np.swapaxes(H_x, -1, -2)
        nu = self.sensor.residual(z, self.sensor.h(x, mu))
        out[ps, js] = _quadratic(nu, C)
        return out

    def _correct(self, ps, slots, z, mean, cov) -> None:
        """Reading ``z`` of landmark ``slots[i]`` in particle ``ps[i]``: proposal (2.0), weight, EKF."""
        k = self.table[ps, slots]
        mu, S_l = self.pool.mean[k], self.pool.cov[k]
        x = mean[ps]
        H_x, H_l = self.sensor.jacobians(x, mu)
        nu = self.sensor.residual(z, self.sensor.h(x, mu))
        Q = H_l @ S_l @ np.swapaxes(H_l, -1, -2) + self.R
        if self.version == 2:
            Sx = cov[ps]
            SxHt = Sx @ np.swapaxes(H_x, -1, -2)
            C = Q + H_x @ SxHt
            C_inv, logdet = _inverse(C)
            K_x = SxHt @ C_inv
            self.log_w[ps] += -0.5 * (_quadratic(nu, C) + logdet) - _LOG_2PI
            x = x + np.einsum("pij,pj->pi", K_x, nu)
            x[:, 2] = wrap(x[:, 2])
            mean[ps] = x
            cov[ps] = Sx - K_x @ C @ np.swapaxes(K_x, -1, -2)
            H_x, H_l = self.sensor.jacobians(x, mu)
            nu = self.sensor.residual(z, self.sensor.h(x, mu))
            Q = H_l @ S_l @ np.swapaxes(H_l, -1, -2) + self.R
        else:
            self.log_w[ps] += -0.5 * (_quadratic(nu, Q) + _inverse(Q)[1]) - _LOG_2PI
        Q_inv = _inverse(Q)[0]
        K = S_l @ np.swapaxes(H_l, -1, -2) @ Q_inv
        mu = mu + np.einsum("pij,pj->pi", K, nu)
        S_new = S_l - K @ Q @ np.swapaxes(K, -1, -2)
        S_new = 0.5 * (S_new + np.swapaxes(S_new, -1, -2))
        self.table[ps, slots] = self.pool.add(mu, S_new)

    def _start(self, ps, slots, z, mean) -> None:
        """A new landmark in slot ``slots[i]`` of particle ``ps[i]`` at the inverse reading from its pose."""
        need = int(slots.max()) + 1
        if need > self.table.shape[1]:
            width = max(need, 2 * self.table.shape[1])
            self.table = _widen(self.table, width, -1)
            self.hits, self.misses, self.born = (
                _widen(a, width, 0) for a in (self.hits, self.misses, self.born)
            )
        x = mean[ps]
        zz = np.broadcast_to(z, (len(ps), 2))
        _, G_z = self.sensor.inverse_jacobians(x, zz)
        S = G_z @ self.R @ np.swapaxes(G_z, -1, -2)
        self.table[ps, slots] = self.pool.add(self.sensor.inverse(x, zz), S)
        self.count[ps] = np.maximum(self.count[ps], slots + 1)
        self.hits[ps, slots], self.misses[ps, slots], self.born[ps, slots] = 1, 0, self.scans
        self.log_w[ps] += self.new_log_likelihood


def _widen(a: np.ndarray, width: int, fill) -> np.ndarray:
    """``a`` (P, w) padded with ``fill`` to (P, width) columns (unchanged if already that wide)."""
    if a.shape[1] >= width:
        return a
    out = np.full((a.shape[0], width), fill, dtype=a.dtype)
    out[:, : a.shape[1]] = a
    return out


def _inverse(C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses (..., 2, 2) and log-determinants (...) of 2x2 covariances, in closed form."""
    a, b, c, d = C[..., 0, 0], C[..., 0, 1], C[..., 1, 0], C[..., 1, 1]
    det = a * d - b * c
    inv = np.stack([np.stack([d, -b], -1), np.stack([-c, a], -1)], -2) / det[..., None, None]
    return inv, np.log(det)


def _quadratic(nu: np.ndarray, C: np.ndarray) -> np.ndarray:
    """nu^T C^-1 nu for (..., 2) innovations and (..., 2, 2) covariances."""
    a, b, d = C[..., 0, 0], 0.5 * (C[..., 0, 1] + C[..., 1, 0]), C[..., 1, 1]
    x, y = nu[..., 0], nu[..., 1]
    return (d * x * x - 2.0 * b * x * y + a * y * y) / (a * d - b * b)
