"""EKF (or UKF) localization against a known map of point landmarks: the chapter's four steps.

Prediction by a motion model with input-space noise, observation of landmarks by id, matching by the NIS
chi-square validation test (a reading whose NIS exceeds the gate is discarded), and the Kalman estimation step
(12.24)-(12.30). The state starts with the planar pose ``[x, y, theta]`` (world frame, m and rad); further
states (e.g. the command calibration of ``locmap.localization.calibration``) follow it. ``LandmarkLocalizer``
holds the belief and records it at estimate epochs, with what an RTS smoother needs; ``smooth`` runs the
smoother over a finished run. ``pose_from_landmarks`` gives a fix from range-bearing readings and
``first_fix`` the first consistent one of a stream, by consensus (robust to outliers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import as_covariance, as_points, as_vector
from ..errors import GeometryError, InputError
from ..estimation import ekf as _ekf
from ..estimation import partitioned
from ..estimation import ukf as _ukf
from ..estimation.gating import chi2_threshold
from ..estimation.gaussian import Gaussian
from ..estimation.smoother import rts_smooth
from ..geometry.angles import wrap
from ..models.motion import wrap_heading
from ..models.sensors import RangeBearing
from .calibration import (
    N_COMMAND,
    N_FIXED,
    N_MARKOV,
    CalibratedReading,
    CalibratedStep,
    wrap_in_place,
)
from .lag import LaggedStep

__all__ = [
    "CalibratedLocalizer",
    "ESTIMATORS",
    "LandmarkLocalizer",
    "LocalizationRun",
    "PoseMeasurement",
    "command_odometry",
    "first_fix",
    "fix_noise",
    "pose_from_landmarks",
    "relocalization",
    "smooth",
    "start_pose",
]

ESTIMATORS = {"ekf": _ekf, "ukf": _ukf}


def pose_from_landmarks(landmarks, z, R) -> Gaussian:
    """Pose ``N([x, y, theta], P)`` from range-bearing readings ``z`` (k, 2) of ``landmarks`` (k, 2).

    Each reading puts its landmark at p_i = r_i [cos b_i, sin b_i] in the robot frame; the closed-form start
    is the rigid motion that best maps the p_i onto the landmarks (2-D Procrustes: the heading from the
    centred points, theta = atan2(sum p_i x l_i, sum p_i . l_i), then the translation of the centroids),
    refined by Gauss-Newton on the range-bearing residuals weighted by ``R`` ((2, 2) for every reading, or
    (k, 2, 2) one each). Needs k >= 2 distinct landmarks. The covariance is the Gauss-Newton one,
    (sum H_i^T R_i^-1 H_i)^-1 with H_i the range-bearing Jacobian at the fix.
    """
    lm = as_points(landmarks, "landmarks", 2)
    z = as_points(z, "z", 2)
    R = np.asarray(R, dtype=float)
    if R.shape != (lm.shape[0], 2, 2):
        R = as_covariance(R, "R", 2)
    if lm.shape[0] != z.shape[0]:
        raise InputError(f"landmarks ({lm.shape[0]}) and z ({z.shape[0]}) must have one row each")
    if lm.shape[0] < 2 or np.max(np.ptp(lm, axis=0)) < 1e-9:
        raise GeometryError("a pose from landmarks needs at least two distinct landmarks")
    pose = _procrustes(lm[None], z[None])[0]
    W = np.linalg.inv(np.broadcast_to(R, (lm.shape[0], 2, 2)))
    try:
        for _ in range(_GN_ITERATIONS):
            info, grad = _normal_equations(pose, lm, z, W)
            step = np.linalg.solve(info, grad)
            pose = wrap_heading(pose + step)
            if np.max(np.abs(step)) < 1e-9:
                break
        P = np.linalg.inv(_normal_equations(pose, lm, z, W)[0])
    except np.linalg.LinAlgError:
        raise GeometryError("the landmark geometry does not determine the pose") from None
    return Gaussian(pose, 0.5 * (P + P.T))


def _normal_equations(pose, lm, z, W) -> tuple[np.ndarray, np.ndarray]:
    """(sum H_i^T W_i H_i (3, 3), sum H_i^T W_i e_i (3,)) of range-bearing readings ``z`` (k, 2) of ``lm``
    (k, 2) at ``pose``, e_i the wrapped residual and H_i the Jacobian of [r, atan2(dy, dx) - theta]."""
    dx, dy = lm[:, 0] - pose[0], lm[:, 1] - pose[1]
    q = dx * dx + dy * dy
    r = np.sqrt(q)
    H = np.zeros((lm.shape[0], 2, 3))
    H[:, 0, 0], H[:, 0, 1] = -dx / r, -dy / r
    H[:, 1, 0], H[:, 1, 1], H[:, 1, 2] = dy / q, -dx / q, -1.0
    e = np.column_stack([z[:, 0] - r, wrap(z[:, 1] - np.arctan2(dy, dx) + pose[2])])
    WH = W @ H
    return np.einsum("kji,kjl->il", H, WH), np.einsum("kji,kj->i", WH, e)


_GN_ITERATIONS = 10
_POSE = slice(0, 3)
_COMMAND = slice(0, N_COMMAND)  # the calibrated filter's pose and command states


def _procrustes(lm, z) -> np.ndarray:
    """Closed-form poses ``(B, 3)`` mapping readings ``z`` (B, k, 2) onto the landmarks ``lm`` (B, k, 2)."""
    p = z[..., :1] * np.stack([np.cos(z[..., 1]), np.sin(z[..., 1])], axis=-1)
    pc, lc = p - p.mean(axis=-2, keepdims=True), lm - lm.mean(axis=-2, keepdims=True)
    cross = np.sum(pc[..., 0] * lc[..., 1] - pc[..., 1] * lc[..., 0], axis=-1)
    theta = np.arctan2(cross, np.sum(pc * lc, axis=(-2, -1)))
    c, s = np.cos(theta), np.sin(theta)
    pm = p.mean(axis=-2)
    tx = lm[..., 0].mean(axis=-1) - (c * pm[:, 0] - s * pm[:, 1])
    ty = lm[..., 1].mean(axis=-1) - (s * pm[:, 0] + c * pm[:, 1])
    return np.column_stack([tx, ty, wrap(theta)])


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

    def observe(self, landmark_id: int, z, sensor=None, R=None) -> bool | None:
        """Update with reading ``z`` of landmark ``landmark_id``: True used, False gated, None unknown id.

        ``sensor`` and its noise ``R`` default to the localizer's; pass them for a reading of another sensor
        (a range-only beacon, a bearing-only camera, ...): any number of sensors feed one filter this way.
        """
        row = self._rows.get(int(landmark_id))
        if row is None:
            self.counters["unknown_id"] += 1
            return None
        if (sensor is None) != (R is None):
            raise InputError("observe needs both sensor and R, or neither (the localizer's own)")
        sensor, R = (self.sensor, self.R) if sensor is None else (sensor, as_covariance(R, "R"))
        model = PoseMeasurement(sensor.toward(self._xy[row]), self.belief.dim)
        z = np.atleast_1d(np.asarray(z, dtype=float))
        if self._prior is None:
            self._prior = self.belief
        belief, info = self._est.update(self.belief, z, model, R, gate=self.gate)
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
    States with zero variance throughout are kept as filtered.
    """
    if run.F is None:
        raise InputError("smoothing needs a run recorded with track_jacobians=True")
    N = len(run.t)
    heading = np.empty(2 * N)
    heading[0::2], heading[1::2] = run.means_p[:, 2], run.means[:, 2]
    heading = np.unwrap(heading)
    xf, xp = run.means.copy(), run.means_p.copy()
    xp[:, 2], xf[:, 2] = heading[0::2], heading[1::2]
    # states that never had variance (a frozen calibration) stay as filtered; the others are smoothed
    a = np.flatnonzero(np.min(np.diagonal(run.covs_p, axis1=1, axis2=2), axis=0) > 0)
    block = np.ix_(range(N), a, a)
    xs_a, Ps_a = rts_smooth(xf[:, a], run.covs[block], xp[:, a], run.covs_p[block], run.F[block])
    xs, Ps = xf, np.zeros_like(run.covs)
    xs[:, a], Ps[block] = xs_a, Ps_a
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
    *,
    range_scale_std=(0.0, 0.0),
    motion_scale_std=(0.0, 0.0),
    max_std: float = math.inf,
):
    """The first consistent closed-form fix: (index of the last reading used, its time, Gaussian), or None.

    Scans readings ``z`` (K, 2) of landmark ``ids`` (K,) at times ``t`` (K,) [s] in order. At each reading,
    those of the last ``window`` seconds of map landmarks are the candidates; ``odometry`` (K, 3), the
    dead-reckoned pose at each reading in any fixed frame, carries the earlier readings into the robot frame
    of the latest one (without it the robot is assumed still over the window). A reading's noise is ``R``
    (2, 2) with the range variance raised by r^2 (s^2 + d^2 b^4) for ``range_scale_std`` = (s, d), the
    prior stds of the range scale and of its distortion across the field of view [1/rad^2]
    (``SensorCalibration``), and for a reading carried by the odometry over a distance ds and a turn dtheta,
    by (v ds)^2 in range and (w dtheta)^2 + (v ds / r)^2 in bearing for ``motion_scale_std`` = (v, w), the
    uncertainty of the commanded speed and turn-rate scales. The fix is found by consensus (``_consensus``):
    every pair of readings of two landmarks proposes a pose, the one whose readings within the ``gate``
    (chi-square, 2 dof) cover the most landmarks wins, and its fix is refined on those readings; it is
    accepted once they cover ``min_landmarks`` distinct landmarks and determine x and y to ``max_std`` [m].
    """
    t = as_vector(t, "t")
    z = as_points(z, "z", 2)
    ids = np.asarray(ids)
    R = as_covariance(R, "R", 2)
    rows = {int(i): k for k, i in enumerate(np.asarray(landmark_ids).tolist())}
    xy = as_points(landmark_xy, "landmark_xy", 2)
    known = np.array([int(i) in rows for i in ids.tolist()], dtype=bool)
    limit = chi2_threshold(gate, 2)
    scale_var = np.asarray(range_scale_std, dtype=float) ** 2
    motion_var = np.asarray(motion_scale_std, dtype=float) ** 2
    odo = None if odometry is None else as_points(odometry, "odometry", 3)
    for j in np.flatnonzero(known):
        idx = np.flatnonzero(known[: j + 1] & (t[: j + 1] >= t[j] - window))
        if len({int(i) for i in ids[idx]}) < min_landmarks:
            continue
        zj = z[idx] if odo is None else _carried(z[idx], odo[idx], odo[j])
        Rj = np.broadcast_to(R, (len(idx), 2, 2)).copy()
        Rj[:, 0, 0] += zj[:, 0] ** 2 * (scale_var[0] + scale_var[1] * zj[:, 1] ** 4)
        if odo is not None:
            moved = motion_var[0] * np.sum((odo[idx, :2] - odo[j, :2]) ** 2, axis=1)
            Rj[:, 0, 0] += moved
            Rj[:, 1, 1] += motion_var[1] * (odo[idx, 2] - odo[j, 2]) ** 2 + moved / zj[:, 0] ** 2
        fix = _consensus(xy[[rows[int(i)] for i in ids[idx]]], zj, Rj, ids[idx], limit, min_landmarks)
        if fix is not None and math.sqrt(max(fix.cov[0, 0], fix.cov[1, 1])) <= max_std:
            return int(j), float(t[j]), fix
    return None


def _consensus(lm, z, R, ids, limit: float, min_landmarks: int) -> Gaussian | None:
    """A fix of the readings ``z`` (k, 2) of ``lm`` (k, 2), noise ``R`` (k, 2, 2), robust to outliers.

    Each pair of readings of distinct landmarks gives a closed-form pose; the pose whose inliers (NIS <=
    ``limit``) cover the most distinct ``ids`` (then: the most readings) is refined on its inliers by
    ``pose_from_landmarks``, and the inliers of the refined fix are taken again until they settle. None
    unless they cover ``min_landmarks`` landmarks and every one passes against the final fix.
    """
    a, b = np.triu_indices(len(z), 1)
    keep = ids[a] != ids[b]
    a, b = a[keep], b[keep]
    if len(a) == 0:
        return None
    pair = np.stack([a, b], axis=1)
    poses = _procrustes(lm[pair], z[pair])
    inlier = _nis(poses, lm, z, R) <= limit  # (pairs, k)
    labels = np.unique(ids, return_inverse=True)[1]
    covered = np.zeros((len(poses), labels.max() + 1), dtype=bool)
    rows = np.repeat(np.arange(len(poses)), len(z))
    covered[rows[inlier.ravel()], np.tile(labels, len(poses))[inlier.ravel()]] = True
    best = int(np.lexsort((-inlier.sum(axis=1), -covered.sum(axis=1)))[0])
    use = inlier[best]
    for _ in range(3):
        if len(np.unique(ids[use])) < 2:
            return None
        try:
            fix = pose_from_landmarks(lm[use], z[use], R[use])
        except GeometryError:
            return None
        again = _nis(fix.mean[None], lm, z, R)[0] <= limit
        if np.array_equal(again, use):
            break
        use = again
    if len(np.unique(ids[use])) < min_landmarks:
        return None
    return fix


def _nis(poses, lm, z, R) -> np.ndarray:
    """NIS ``(B, k)`` of readings ``z`` (k, 2) of ``lm`` (k, 2) with noise ``R`` (k, 2, 2) at ``poses``
    (B, 3)."""
    d = lm[None] - poses[:, None, :2]
    zhat_b = np.arctan2(d[..., 1], d[..., 0]) - poses[:, None, 2]
    e = np.stack([z[:, 0] - np.hypot(d[..., 0], d[..., 1]), wrap(z[:, 1] - zhat_b)], axis=-1)
    return np.einsum("bki,kij,bkj->bk", e, np.linalg.inv(R), e)


def fix_noise(range_var: float, bearing_var: float) -> np.ndarray:
    """Reading noise (2, 2) for a closed-form fix: the range and bearing variances [m^2, rad^2] plus the
    robot's motion over the fix's window (0.05 m, 0.05/3 rad)."""
    return np.diag([range_var + 0.05**2, bearing_var + (0.05 / 3.0) ** 2])


def command_odometry(t_cmd, v, omega, t) -> np.ndarray:
    """Poses (K, 3) [m, m, rad] at times ``t`` (K,) dead-reckoned from held velocity commands ``v`` [m/s],
    ``omega`` [rad/s] given at times ``t_cmd`` (midpoint heading), in the frame of the first command; the
    heading is continuous (not wrapped). Zeros without commands."""
    t = np.asarray(t, dtype=float)
    if len(t_cmd) == 0:
        return np.zeros((len(t), 3))
    tc = np.append(t_cmd, max(float(t_cmd[-1]), float(np.max(t, initial=t_cmd[-1]))))
    dt = np.diff(tc)
    heading = np.concatenate([[0.0], np.cumsum(omega * dt)])
    mid = heading[:-1] + 0.5 * omega * dt
    x = np.concatenate([[0.0], np.cumsum(v * dt * np.cos(mid))])
    y = np.concatenate([[0.0], np.cumsum(v * dt * np.sin(mid))])
    return np.column_stack([np.interp(t, tc, x), np.interp(t, tc, y), np.interp(t, tc, heading)])


def start_pose(
    t,
    ids,
    z,
    landmark_ids,
    landmark_xy,
    R_fix,
    window: float,
    min_landmarks: int,
    odometry,
    truth=None,
    t_begin=0.0,
    *,
    range_scale_std=(0.0, 0.0),
    motion_scale_std=(0.0, 0.0),
    max_std: float = math.inf,
) -> tuple[float, Gaussian] | None:
    """(start time [s], pose Gaussian): with a ``truth`` trajectory, its pose at max(``t_begin``, its first
    time) with variances 1e-10 (its error there is zero: a wider prior reads as underconfidence in the first
    steps' NEES); otherwise the ``first_fix`` of the readings (None without one)."""
    if truth is not None:
        t0 = max(float(t_begin), float(truth.t[0]))
        return t0, Gaussian(truth.interpolate(np.array([t0])).planar[0], np.diag([1e-10, 1e-10, 1e-10]))
    fix = first_fix(
        t,
        ids,
        z,
        landmark_ids,
        landmark_xy,
        R_fix,
        window,
        min_landmarks,
        odometry=odometry,
        range_scale_std=range_scale_std,
        motion_scale_std=motion_scale_std,
        max_std=max_std,
    )
    return None if fix is None else (fix[1], fix[2])


def relocalization(
    t,
    ids,
    z,
    landmark_ids,
    landmark_xy,
    R_fix,
    window: float,
    min_landmarks: int,
    odometry,
    j: int,
    *,
    range_scale_std=(0.0, 0.0),
    motion_scale_std=(0.0, 0.0),
    max_std: float = math.inf,
) -> Gaussian | None:
    """A closed-form pose at reading ``j`` from the readings of the ``window`` [s] before it (``first_fix``),
    moved from the fix's reading to reading ``j`` by the dead-reckoned ``odometry`` (K, 3); None without a
    consistent fix."""
    lo = int(np.searchsorted(t, t[j] - window))
    w = slice(lo, j + 1)
    fix = first_fix(
        t[w],
        ids[w],
        z[w],
        landmark_ids,
        landmark_xy,
        R_fix,
        window,
        min_landmarks,
        odometry=odometry[w],
        range_scale_std=range_scale_std,
        motion_scale_std=motion_scale_std,
        max_std=max_std,
    )
    if fix is None:
        return None
    i, _, pose = fix
    a, b = odometry[lo + i], odometry[j]
    c, sn = np.cos(a[2]), np.sin(a[2])
    d = np.array([c * (b[0] - a[0]) + sn * (b[1] - a[1]), -sn * (b[0] - a[0]) + c * (b[1] - a[1])])
    x, y, th = pose.mean
    moved = np.array(
        [
            x + np.cos(th) * d[0] - np.sin(th) * d[1],
            y + np.sin(th) * d[0] + np.cos(th) * d[1],
            th + b[2] - a[2],
        ]
    )
    return Gaussian(wrap_heading(moved), pose.cov)


def _carried(z, poses, to):
    """Range-bearing readings ``z`` (k, 2) taken at ``poses`` (k, 3) as seen from the pose ``to`` (3,)."""
    world = RangeBearing().inverse(poses, z)
    return RangeBearing().h(to, world)


class CalibratedLocalizer:
    """Known-map localization over the calibrated state of ``locmap.localization.calibration``.

    The state is [x, y, theta, k_v, k_w, b_w, c_v, k_s, s_r, d_r, o_r, b_b, c_r, e_1..e_M] (n = 13 + M):
    the pose, the command calibration (``CommandCalibration``), the range-bearing sensor's scale, distortion,
    offset and Gauss-Markov bearing error, and the range errors common to all landmarks and of each landmark
    (``SensorCalibration``); with ``lag`` the command lag tau [s] follows (n = 14 + M), moved with the
    command states by ``LaggedStep`` (``locmap.localization.lag``). ``estimator="ekf"`` runs the EKF
    (12.24)-(12.30) in place with the Jacobians' sparsity (only the first eight states, nine with the lag,
    move with the robot, a reading touches nine states:
    ``locmap.estimation.partitioned``); ``predict`` moves it by velocity commands, ``predict_drive`` by a
    drive's odometry; ``"ukf"`` an
    unscented filter on the same models (``AugmentedStep``, ``CalibratedReading``) whose sigma points
    (``locmap.estimation.ukf.sigma_points``) span only the states a step or a reading depends on nonlinearly,
    at sqrt(3) standard deviations, the others following by regression (``_ukf_predict``, ``_ukf_update``).
    ``alpha`` is the unicycle input noise of the commanded increments (``Unicycle.input_noise``), ``R``
    (2, 2) the white part of the reading noise, ``gate`` the
    chi-square probability of the NIS test (None: none). ``track_jacobians`` keeps the motion Jacobians for
    ``smooth`` (and records the full covariances; without it only the pose block (3, 3)); ``iterations`` > 1
    iterates the EKF update (IEKF); ``run()`` returns the record as ``LandmarkLocalizer.run`` does.
    """

    def __init__(
        self,
        belief: Gaussian,
        landmark_ids,
        landmark_xy,
        R,
        command,
        sensor,
        alpha,
        *,
        gate: float | None = 0.99,
        estimator: str = "ekf",
        track_jacobians: bool = False,
        iterations: int = 1,
        lag: bool = False,
    ):
        ids = np.asarray(landmark_ids)
        xy = as_points(landmark_xy, "landmark_xy", 2)
        if ids.shape != (xy.shape[0],):
            raise InputError(f"landmark_ids must have shape ({xy.shape[0]},), got {ids.shape}")
        m = xy.shape[0]
        n = N_FIXED + m + int(lag)
        if not isinstance(belief, Gaussian) or belief.dim != n:
            raise InputError(f"belief must be a locmap Gaussian over the {n} calibrated states")
        if estimator not in ESTIMATORS:
            raise InputError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {estimator!r}")
        self.x = np.array(belief.mean, dtype=float)
        self.P = np.array(belief.cov, dtype=float)
        self.R = as_covariance(R, "R", 2)
        self.command, self.sensor = command, sensor
        self.alpha = tuple(float(a) for a in as_vector(alpha, "alpha"))
        if len(self.alpha) != 4:
            raise InputError(f"alpha must have 4 entries, got {len(self.alpha)}")
        if not (isinstance(iterations, int) and iterations >= 1):
            raise InputError(f"iterations must be a positive integer, got {iterations!r}")
        self.iterations = iterations
        self.gate = gate
        self._limit = math.inf if gate is None else chi2_threshold(gate, 2)
        self._ukf = estimator == "ukf"
        self._rows = {int(i): k for k, i in enumerate(ids.tolist())}
        self._xy = xy
        self._track = track_jacobians
        self._F = np.eye(n) if track_jacobians else None
        self._lag = lag
        # the states a command step moves: pose, command calibration (and the lag)
        self._cmd = np.r_[_COMMAND, n - 1] if lag else _COMMAND
        self._cmd_rows = np.arange(n)[self._cmd]
        # the UKF's sigma points span the states that are uncertain (a frozen calibration has zero variance)
        self._active = np.flatnonzero(np.diag(self.P) > 0)
        moved = np.isin(self._active, self._cmd_rows)
        self._moving = self._active[moved]  # moved by the nonlinear command step
        self._still = self._active[~moved]  # sensor constants and decaying Gauss-Markov errors
        self._columns = [CalibratedReading(xy[row], row).states for row in range(m)]
        self._markov = slice(N_MARKOV, N_FIXED + m)  # the Gauss-Markov errors [b_b, c_r, e_1..e_M]
        self._tau = sensor.taus(m)  # their correlation times [s]
        self._stationary = sensor.stationary(m)  # and stationary variances
        self._keep = n if track_jacobians else 3  # covariances recorded: all, or the pose block
        self._prior = None
        self._record: list[tuple] = []
        self._nis: list[float] = []
        self.counters = {"used": 0, "gated_out": 0, "unknown_id": 0, "relocalized": 0}

    @property
    def belief(self) -> Gaussian:
        return Gaussian(self.x.copy(), self.P.copy())

    @property
    def lag(self) -> float | None:
        """The current estimate of the command lag [s] (None where it is not a state)."""
        return float(self.x[-1]) if self._lag else None

    def reset_pose(self, pose: Gaussian) -> None:
        """Relocalize: the pose becomes ``pose`` (mean (3,), covariance (3, 3)), with no correlation."""
        self.x[:3] = pose.mean
        self.P[:3, :] = 0.0
        self.P[:, :3] = 0.0
        self.P[:3, :3] = pose.cov
        self.counters["relocalized"] += 1

    def predict(self, ds: float, dtheta: float, dt: float, rates=(0.0, 0.0)) -> None:
        """Move by the commanded increments ``ds`` [m], ``dtheta`` [rad] held over ``dt`` [s]; where the lag
        is a state, the increments are those at its current estimate (``lag``) and ``rates`` (2,) their
        derivatives by the lag (``HeldCommands.increments``)."""
        a1, a2, a3, a4 = self.alpha
        ads, adth = abs(ds), abs(dtheta)
        U = (max(a3 * ads + a4 * adth, 1e-12), max(a1 * adth + a2 * ads, 1e-12))
        if self._ukf:
            self._ukf_predict(ds, dtheta, dt, U, rates)
            return
        # the command block moves by CalibratedStep, the Gauss-Markov errors decay and the sensor
        # constants stay: (12.39) on the rows and columns that move (locmap.estimation.partitioned)
        x, P = self.x, self.P
        U = np.array(((U[0], 0.0), (0.0, U[1])))
        step = self._step(dt, rates, None)
        F = partitioned.predict(x, P, self._cmd, step, (ds, dtheta), U, self._command_q(dt))
        self._decay(F, self._cmd, dt)

    def _step(self, dt: float, rates, nominal) -> CalibratedStep | LaggedStep:
        """The command block's motion model over ``dt`` (``LaggedStep`` about the current lag, if a state)."""
        step = CalibratedStep(self.command, dt, nominal)
        return LaggedStep(step, tuple(rates), float(self.x[-1])) if self._lag else step

    def _command_q(self, dt: float) -> np.ndarray:
        """Process noise of the command block over ``dt``: ``CommandCalibration.Q`` (and the lag's walk)."""
        Q = self.command.Q(dt)
        if not self._lag:
            return Q
        out = np.zeros((N_COMMAND + 1, N_COMMAND + 1))
        out[:N_COMMAND, :N_COMMAND] = Q
        out[N_COMMAND, N_COMMAND] = self.command.lag_walk**2 * dt
        return out

    def predict_drive(self, model, u, u_cov, dt: float) -> None:
        """Move the pose by a drive's odometry over ``dt`` [s]: ``model`` a MotionModel of the pose (a drive
        of ``locmap.models.drives``) with input ``u`` and its covariance ``u_cov``; the command calibration
        states stay as they are (they describe velocity commands), the range errors decay."""
        F = partitioned.predict(self.x, self.P, _POSE, model, u, u_cov)
        self._decay(F, _POSE, dt)

    def _decay(self, F, moved, dt: float) -> None:
        """The Gauss-Markov errors' step over ``dt``, and the tracked Jacobian of a step that moved the
        states ``moved`` (a slice or indices) by F."""
        d = np.exp(-dt / self._tau)  # SensorCalibration.decay and .q, without their per-call set-up
        partitioned.predict_diagonal(self.x, self.P, self._markov, d, self._stationary * (1.0 - d * d))
        if self._track:
            self._F[moved] = F @ self._F[moved]
            self._F[self._markov] *= d[:, None]

    def observe(self, landmark_id: int, z) -> bool | None:
        """Update with ``z`` = [range, bearing] of ``landmark_id``: True used, False gated, None unknown."""
        row = self._rows.get(int(landmark_id))
        if row is None:
            self.counters["unknown_id"] += 1
            return None
        if self._prior is None:
            self._prior = (self.x.copy(), self.P.copy())
        model = CalibratedReading(self._xy[row], row)
        if self._ukf:
            nis, accepted = self._ukf_update(model, np.asarray(z, dtype=float))
        else:
            nis, accepted = self._ekf_update(model, z)
        self._nis.append(nis)
        if not accepted:
            self.counters["gated_out"] += 1
            return False
        self.counters["used"] += 1
        return True

    def _ukf_predict(self, ds: float, dtheta: float, dt: float, U, rates) -> None:
        """The unscented prediction over the states that move nonlinearly, the rest by regression.

        Sigma points span the uncertain pose and command states a (at most 8, 9 with the lag) and the input
        noise w ~ N(0, diag(U)), L = |a| + 2 <= 11, each moved by ``CalibratedStep`` (``LaggedStep``) with
        the commanded regime (``nominal``). The other states o (sensor constants, Gauss-Markov errors) move
        linearly, x_o' = d_o x_o; their cross-covariance with the moved states is T P_ao d_o, T = C^T P_aa^-1
        the statistical linearization (C the sigma points' covariance of x_a with f). Spread: ``_spread``.
        """
        x, P = self.x, self.P
        a, o = self._moving, self._still
        m = a.shape[0]
        Pa = np.zeros((m + 2, m + 2))
        Pa[:m, :m] = P[np.ix_(a, a)]
        Pa[m:, m:] = np.diag(U)
        D, Wm, Wc = _ukf.sigma_points(np.zeros(m + 2), Pa, _spread(m + 2))
        rows = self._cmd_rows
        at = np.searchsorted(rows, a)  # the moving states' places in the command block
        X = np.broadcast_to(x[rows], (D.shape[0], rows.shape[0])).copy()
        X[:, at] += D[:, :m]
        u = np.array([ds, dtheta]) + D[:, m:]
        Y = self._step(dt, rates, (ds, dtheta)).f(X, u)[:, at]
        mean = Y[0] + Wm @ _wrapped(Y - Y[0])
        dY = _wrapped(Y - mean)
        C = (D[:, :m].T * Wc) @ dY
        T = np.linalg.solve(Pa[:m, :m], C).T
        d = np.exp(-dt / self._tau)
        decay = np.ones(x.shape[0])
        decay[self._markov] = d
        q = np.zeros(x.shape[0])
        q[rows] = np.diag(self._command_q(dt))
        q[self._markov] = self._stationary * (1.0 - d * d)
        x[a] = mean
        x[2] = wrap(x[2])
        x[o] *= decay[o]
        P_ao = T @ P[np.ix_(a, o)] * decay[o]
        P[np.ix_(o, o)] *= np.outer(decay[o], decay[o])
        P[np.ix_(a, a)] = (dY.T * Wc) @ dY
        P[np.ix_(a, o)] = P_ao
        P[np.ix_(o, a)] = P_ao.T
        P.flat[np.arange(x.shape[0]) * (x.shape[0] + 1)] += q
        P[:] = 0.5 * (P + P.T)

    def _ukf_update(self, model, z) -> tuple[float, bool]:
        """The unscented update with sigma points over the uncertain states the reading depends on (pose,
        sensor calibration, the landmark's range error: L <= 9); the others are corrected through their
        regression on those, P_xz = P_xc P_cc^-1 P_cz (exact: h does not depend on them). Spread: ``_spread``;
        the gate tests the NIS before the update."""
        x, P = self.x, self.P
        c = np.intersect1d(self._columns[model.row], self._active)
        D, Wm, Wc = _ukf.sigma_points(np.zeros(c.shape[0]), P[np.ix_(c, c)], _spread(c.shape[0]))
        X = np.broadcast_to(x, (D.shape[0], x.shape[0])).copy()
        X[:, c] += D
        Z = model.h(X)
        zhat = Z[0] + Wm @ model.residual(Z, Z[0])
        dZ = model.residual(Z, zhat)
        S = (dZ.T * Wc) @ dZ + self.R
        Pxz = P[:, c] @ np.linalg.solve(P[np.ix_(c, c)], (D.T * Wc) @ dZ)
        nu = model.residual(z, zhat)
        Si = np.linalg.inv(S)
        nis = float(nu @ Si @ nu)
        if nis > self._limit:
            return nis, False
        K = Pxz @ Si
        x += K @ nu
        x[2] = wrap(x[2])
        P -= K @ S @ K.T
        P[:] = 0.5 * (P + P.T)
        return nis, True

    def _ekf_update(self, model, z) -> tuple[float, bool]:
        """The EKF update (12.27)-(12.30) on the reading's nine states, iterated (Gauss-Newton on the prior
        and the reading) up to ``iterations`` times; the gate tests the NIS at the prior."""
        info = partitioned.update(
            self.x,
            self.P,
            self._columns[model.row],
            np.asarray(z, dtype=float),
            model.local,
            self.R,
            gate=self.gate,
            normalize=wrap_in_place,
            iterations=self.iterations,
        )
        return info.nis, info.accepted

    def record(self, t: float) -> None:
        """Close an estimate epoch at ``t`` [s] (as ``LandmarkLocalizer.record``)."""
        k = self._keep
        x, P = self.x.copy(), self.P[:k, :k].copy()
        prior = (x, P) if self._prior is None else (self._prior[0], self._prior[1][:k, :k])
        F = self._F.copy() if self._track else None
        self._record.append((float(t), x, P, prior, F))
        self._prior = None
        if self._track:
            self._F = np.eye(self.x.shape[0])

    def run(self) -> LocalizationRun:
        """The record so far."""
        if not self._record:
            raise InputError("no estimate epoch was recorded")
        t = np.array([r[0] for r in self._record])
        means = np.stack([r[1] for r in self._record])
        covs = np.stack([r[2] for r in self._record])
        means_p = np.stack([r[3][0] for r in self._record])
        covs_p = np.stack([r[3][1] for r in self._record])
        F = np.stack([r[4] for r in self._record]) if self._track else None
        return LocalizationRun(t, means, covs, means_p, covs_p, F, dict(self.counters), np.array(self._nis))


def _spread(L: int) -> _ukf.SigmaParams:
    """Sigma points at sqrt(3) standard deviations for a state of dimension ``L``: alpha^2 L = 3 (Julier's
    L + kappa = 3, which matches a Gaussian's fourth moment along each axis, by the scaling alpha so that the
    covariance weights stay non-negative for L <= 10); with the default alpha = 1 the points of the 28
    uncertain MR.CLAM states lay 5.3 sigma out, a heading 0.4 rad uncertain after a spin put bearings 2 rad
    off, far outside the camera's field of view where the range distortion d_r b^2 holds."""
    return _ukf.SigmaParams(alpha=math.sqrt(3.0 / L))


def _wrapped(d: np.ndarray) -> np.ndarray:
    """Differences ``(..., k)`` of pose-first states with the heading (column 2) wrapped."""
    d[..., 2] = wrap(d[..., 2])
    return d
