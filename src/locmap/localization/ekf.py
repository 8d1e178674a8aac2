"""EKF (or UKF) localization against a known map of point landmarks: the chapter's four steps.

Prediction by a motion model with input-space noise, observation of landmarks by id, matching by the NIS
chi-square validation test (a reading whose NIS exceeds the gate is discarded), and the Kalman estimation step
(12.24)-(12.30). The state starts with the planar pose ``[x, y, theta]`` (world frame, m and rad); further
states (e.g. the command calibration of ``locmap.localization.calibration``) follow it. ``LandmarkLocalizer``
holds the belief and records it at estimate epochs, with what an RTS smoother needs; ``smooth`` runs the
smoother over a finished run. ``pose_from_landmarks`` gives the first fix from range-bearing readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import as_covariance, as_points, as_vector
from ..errors import GeometryError, InputError
from ..estimation import ekf as _ekf
from ..estimation import ukf as _ukf
from ..estimation.gating import chi2_threshold
from ..estimation.gaussian import Gaussian
from ..estimation.smoother import rts_smooth
from ..geometry.angles import wrap
from ..models.motion import wrap_heading
from ..models.sensors import RangeBearing

ESTIMATORS = {"ekf": _ekf, "ukf": _ukf}


def pose_from_landmarks(landmarks, z, R) -> Gaussian:
    """Closed-form pose ``N([x, y, theta], P)`` from range-bearing readings ``z`` (k, 2) of ``landmarks``.

    Each reading puts its landmark at p_i = r_i [cos b_i, sin b_i] in the robot frame; the pose is the rigid
    motion that best maps the p_i onto the landmarks (2-D Procrustes: the heading from the centred points,
    theta = atan2(sum p_i x l_i, sum p_i . l_i), then the translation of the centroids). Needs k >= 2 distinct
    landmarks. The covariance is the Gauss-Newton one, (sum H_i^T R^-1 H_i)^-1 with H_i the range-bearing
    Jacobian at the fix (R (2, 2) the reading's noise).
    """
    lm = as_points(landmarks, "landmarks", 2)
    z = as_points(z, "z", 2)
    R = as_covariance(R, "R", 2)
    if lm.shape[0] != z.shape[0]:
        raise InputError(f"landmarks ({lm.shape[0]}) and z ({z.shape[0]}) must have one row each")
    if lm.shape[0] < 2 or np.max(np.ptp(lm, axis=0)) < 1e-9:
        raise GeometryError("a pose from landmarks needs at least two distinct landmarks")
    p = z[:, :1] * np.column_stack([np.cos(z[:, 1]), np.sin(z[:, 1])])
    pc, lc = p - p.mean(axis=0), lm - lm.mean(axis=0)
    theta = math.atan2(float(np.sum(pc[:, 0] * lc[:, 1] - pc[:, 1] * lc[:, 0])), float(np.sum(pc * lc)))
    c, s = math.cos(theta), math.sin(theta)
    t = lm.mean(axis=0) - p.mean(axis=0) @ np.array([[c, s], [-s, c]])
    pose = np.array([t[0], t[1], wrap(theta)])
    H, _ = RangeBearing().jacobians(pose, lm)
    info = np.einsum("kji,jl,klm->im", H, np.linalg.inv(R), H)
    try:
        P = np.linalg.inv(info)
    except np.linalg.LinAlgError:
        raise GeometryError("the landmark geometry does not determine the pose") from None
    return Gaussian(pose, 0.5 * (P + P.T))


@dataclass(frozen=True)
class PoseMeasurement:
    """A pose-only MeasurementModel (``h`` of ``[x, y, theta]``) lifted to an n-state starting with it."""

    model: object
    n: int

    def h(self, x) -> np.ndarray:
        return self.model.h(np.asarray(x)[..., :3])

    def jacobian(self, x) -> np.ndarray:
        H = np.zeros(self.model.h(x[:3]).shape + (self.n,))
        H[:, :3] = self.model.jacobian(x[:3])
        return H

    def residual(self, z, zhat) -> np.ndarray:
        return self.model.residual(z, zhat)

    def normalize(self, x) -> np.ndarray:
        return wrap_heading(x)


@dataclass(frozen=True)
class LocalizationRun:
    """A finished run at its estimate epochs, in the index convention of ``locmap.estimation.smoother``.

    ``t`` (N,) [s]; ``means``/``covs`` (N, n)/(N, n, n) the filtered belief after epoch k; ``means_p``/
    ``covs_p`` the prediction into epoch k from epoch k - 1 (the belief before epoch k's update); ``F``
    (N, n, n) the Jacobian of the motion from epoch k - 1 to k (the product of the steps' Jacobians), or None
    when not tracked. ``counters``: readings ``used``, ``gated_out``, ``unknown_id``; ``nis`` (used and gated
    readings, in order).
    """

    t: np.ndarray
    means: np.ndarray
    covs: np.ndarray
    means_p: np.ndarray
    covs_p: np.ndarray
    F: np.ndarray | None
    counters: dict
    nis: np.ndarray


class LandmarkLocalizer:
    """The filter loop's state: a belief, the map, and the record of estimate epochs.

    ``estimator`` is ``"ekf"`` or ``"ukf"`` (``locmap.estimation.ekf``/``ukf``). ``landmark_ids`` (M,) and
    ``landmark_xy`` (M, 2) are the known map; ``sensor`` a point sensor (default ``RangeBearing()``) and ``R``
    its reading noise; ``gate`` the chi-square probability of the NIS test (None: no gating).
    ``track_jacobians`` keeps the motion Jacobians for ``smooth``.
    """

    def __init__(
        self,
        belief: Gaussian,
        landmark_ids,
        landmark_xy,
        R,
        *,
        sensor=None,
        gate: float | None = 0.99,
        estimator: str = "ekf",
        track_jacobians: bool = False,
    ):
        if not isinstance(belief, Gaussian) or belief.dim < 3:
            raise InputError("belief must be a locmap Gaussian over a state that starts with [x, y, theta]")
        if estimator not in ESTIMATORS:
            raise InputError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {estimator!r}")
        ids = np.asarray(landmark_ids)
        xy = as_points(landmark_xy, "landmark_xy", 2)
        if ids.shape != (xy.shape[0],):
            raise InputError(f"landmark_ids must have shape ({xy.shape[0]},), got {ids.shape}")
        self.belief = belief
        self.sensor = RangeBearing() if sensor is None else sensor
        self.R = as_covariance(R, "R")
        self.gate = gate
        self._est = ESTIMATORS[estimator]
        self._rows = {int(i): k for k, i in enumerate(ids.tolist())}
        self._xy = xy
        self._track = track_jacobians
        n = belief.dim
        self._F = np.eye(n)
        self._prior: Gaussian | None = None
        self._record: list[tuple] = []
        self._nis: list[float] = []
        self.counters = {"used": 0, "gated_out": 0, "unknown_id": 0}

    def predict(self, model, u, u_cov=None, Q=None) -> None:
        """Propagate the belief through ``model`` (a MotionModel over the whole state) with input ``u``."""
        if self._track:
            F, _ = model.jacobians(self.belief.mean, np.asarray(u, dtype=float))
            self._F = F @ self._F
        self.belief = self._est.predict(self.belief, model, u, u_cov, Q)

    def observe(self, landmark_id: int, z) -> bool | None:
        """Update with reading ``z`` of landmark ``landmark_id``: True used, False gated, None unknown id."""
        row = self._rows.get(int(landmark_id))
        if row is None:
            self.counters["unknown_id"] += 1
            return None
        model = PoseMeasurement(self.sensor.toward(self._xy[row]), self.belief.dim)
        z = np.atleast_1d(np.asarray(z, dtype=float))
        if self._prior is None:
            self._prior = self.belief
        belief, info = self._est.update(self.belief, z, model, self.R, gate=self.gate)
        self._nis.append(info.nis)
        if not info.accepted:
            self.counters["gated_out"] += 1
            return False
        self.counters["used"] += 1
        self.belief = belief
        return True

    def record(self, t: float) -> None:
        """Close an estimate epoch at ``t`` [s]: the belief, the prediction into it (the belief before this
        epoch's first update) and the motion Jacobian since the previous epoch."""
        prior = self.belief if self._prior is None else self._prior
        F = self._F
        if self._record and self._record[-1][0] == float(t):  # one epoch per time: merge with the last
            _, _, prior, F_last = self._record.pop()
            F = F.dot(F_last)
        self._record.append((float(t), self.belief, prior, F))
        self._prior = None
        self._F = np.eye(self.belief.dim)

    def run(self) -> LocalizationRun:
        """The record so far."""
        if not self._record:
            raise InputError("no estimate epoch was recorded")
        t = np.array([r[0] for r in self._record])
        means = np.stack([r[1].mean for r in self._record])
        covs = np.stack([r[1].cov for r in self._record])
        means_p = np.stack([r[2].mean for r in self._record])
        covs_p = np.stack([r[2].cov for r in self._record])
        F = np.stack([r[3] for r in self._record]) if self._track else None
        return LocalizationRun(t, means, covs, means_p, covs_p, F, dict(self.counters), np.array(self._nis))


def smooth(run: LocalizationRun) -> tuple[np.ndarray, np.ndarray]:
    """RTS-smoothed means ``(N, n)`` (heading wrapped) and covariances ``(N, n, n)`` of a run with Jacobians.

    The smoother differences headings (x_s[k+1] - x_p[k+1]), so the filtered and predicted headings are first
    unwrapped together, in the order they were produced (p[0], f[0], p[1], f[1], ...), and the result wrapped.
    """
    if run.F is None:
        raise InputError("smoothing needs a run recorded with track_jacobians=True")
    N = len(run.t)
    heading = np.empty(2 * N)
    heading[0::2], heading[1::2] = run.means_p[:, 2], run.means[:, 2]
    heading = np.unwrap(heading)
    xf, xp = run.means.copy(), run.means_p.copy()
    xp[:, 2], xf[:, 2] = heading[0::2], heading[1::2]
    xs, Ps = rts_smooth(xf, run.covs, xp, run.covs_p, run.F)
    return wrap_heading(xs), Ps


def first_fix(
    t,
    ids,
    z,
    landmark_ids,
    landmark_xy,
    R,
    window: float = 5.0,
    min_landmarks: int = 3,
    gate: float = 0.99,
    odometry=None,
):
    """The first consistent closed-form fix: (index of the last reading used, its time, Gaussian), or None.

    Scans readings ``z`` (K, 2) of landmark ``ids`` (K,) at times ``t`` (K,) [s] in order. At each reading,
    those of the last ``window`` seconds of map landmarks give a fix by ``pose_from_landmarks``; ``odometry``
    (K, 3), the dead-reckoned pose at each reading in any fixed frame, carries the earlier readings into the
    robot frame of the latest one (without it the robot is assumed still over the window). The reading
    with the largest NIS against the fix is dropped while it exceeds the ``gate`` (chi-square, 2 dof), and the
    fix is accepted once every remaining reading passes and they cover ``min_landmarks`` distinct landmarks.
    """
    t = as_vector(t, "t")
    z = as_points(z, "z", 2)
    ids = np.asarray(ids)
    R = as_covariance(R, "R", 2)
    rows = {int(i): k for k, i in enumerate(np.asarray(landmark_ids).tolist())}
    xy = as_points(landmark_xy, "landmark_xy", 2)
    known = np.array([int(i) in rows for i in ids.tolist()], dtype=bool)
    limit = chi2_threshold(gate, 2)
    sensor = RangeBearing()
    R_inv = np.linalg.inv(R)
    odo = None if odometry is None else as_points(odometry, "odometry", 3)
    for j in np.flatnonzero(known):
        idx = np.flatnonzero(known[: j + 1] & (t[: j + 1] >= t[j] - window))
        while len({int(i) for i in ids[idx]}) >= min_landmarks:
            lm = xy[[rows[int(i)] for i in ids[idx]]]
            zj = z[idx] if odo is None else _carried(z[idx], odo[idx], odo[j])
            try:
                fix = pose_from_landmarks(lm, zj, R)
            except GeometryError:
                break
            e = sensor.residual(zj, sensor.h(fix.mean, lm))
            nis = np.einsum("ki,ij,kj->k", e, R_inv, e)
            worst = int(np.argmax(nis))
            if nis[worst] <= limit:
                return int(j), float(t[j]), fix
            idx = np.delete(idx, worst)
    return None


def _carried(z, poses, to):
    """Range-bearing readings ``z`` (k, 2) taken at ``poses`` (k, 3) as seen from the pose ``to`` (3,)."""
    world = RangeBearing().inverse(poses, z)
    return RangeBearing().h(to, world)
