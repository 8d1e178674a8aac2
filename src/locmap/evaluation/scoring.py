"""The one scorer of a run: an estimate against its reference, in the frame and dimension it declares.

Kinds of estimates (``KINDS``): ``pose2`` (x, y, theta), ``pose3`` (x, y, z and a rotation), ``position2``
(x, y) and ``position3`` (x, y, z). The truth is interpolated at the estimate's epochs inside its span and
taken to the estimate's dimension (a planar estimate is scored in x-y and yaw). The estimate is aligned onto
it as its frame needs (``align``: none, origin, se2, se3, sim3), and the scores are those ``locmap eval``
computes from the two files the run writes:

- ``ate_rmse_m``, ``ate_max_m`` (position error after alignment), ``heading_rmse_rad`` (planar poses) or
  ``rotation_rmse_rad`` (3-D poses), ``horizontal_rmse_m`` and ``vertical_rmse_m`` (3-D results);
- ``ate_alignment`` and ``T_truth_estimate`` (4x4, [s R | t]) so that ``locmap eval ape --align`` reproduces
  the ATE; ``coverage``, the fraction of the truth's time span between the first and last scored estimate;
- ``rpe``: the relative position error over pose pairs ``RPE_DELTA_M`` metres of travel apart;
- NEES (``nees_mean``, ``nees_within_95``) only where the estimate and the truth share a frame (``none``),
  over the error coordinates ``error_labels`` gives, with the 3-sigma coverage of each component;
- ``final_position_error_m`` and ``error_per_100m`` (drift) for odometry (``origin``), with the relative
  errors odometry is judged by: ``rpe_1_frame`` (consecutive poses, ``frame_error``) and ``kitti`` (KITTI's
  segment errors over ``KITTI_LENGTHS_M``, ``kitti_error``); and
  ``converged_after_s`` / ``localized_after_s`` for estimates in the truth's frame;
- ``outages``: the horizontal error at the start, end and worst of given time windows (``outage_errors``,
  for simulated GNSS outages);
- ``rpe_10m``: the mean translation and rotation errors over pose pairs 10 m of travel apart (Kuemmerle et
  al. 2009), for SLAM (``se2``/``se3``) results;
- ``loops``: the precision and recall of reported loop pairs against the truth
  (``slam.place_recognition.precision_recall``);
- ``holdout_*``: the estimate against position fixes withheld from it (``holdout_errors``), with or
  without ground truth.

Landmark maps are scored after the SE(2) fit of the map onto the surveyed landmarks (``score_landmarks``),
occupancy grids by their agreement with the scans drawn at the truth (``score_map``, ``evaluation.maps``), and
estimates with no ground truth against position fixes such as GPS (``score_against_fixes``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.special import gammaincinv

from ..data.recording import LandmarkMap
from ..data.trajectory import Trajectory
from ..errors import GeometryError, InputError
from ..geometry.angles import wrap
from ..slam.place_recognition import precision_recall
from .align import METHODS, Alignment, se2_alignment
from .align import align as align_trajectories
from .consistency import chi2_interval, fraction_within
from .maps import map_agreement, planar_transform
from .metrics import pairs_by_path, rotation_angles

__all__ = [
    "CONVERGED_HOLD_S",
    "CONVERGED_RADIUS_M",
    "KINDS",
    "RPE_DELTA_M",
    "Scores",
    "convergence",
    "drift",
    "error_labels",
    "frame_error",
    "holdout_errors",
    "health_scores",
    "kitti_error",
    "mean_relative_error",
    "outage_errors",
    "relative_error",
    "score",
    "score_against_fixes",
    "score_landmarks",
    "score_map",
    "to_dimension",
    "verdicts",
]

KINDS = ("pose2", "pose3", "position2", "position3")
RPE_DELTA_M = 1.0  # m of travel between the poses of an RPE pair
KITTI_LENGTHS_M = (10.0, 20.0, 30.0, 40.0, 50.0)  # segment lengths for indoor logs (KITTI's: 100..800 m)
CONVERGED_RADIUS_M = 0.5  # m: "localized" means within this distance of the truth ...
CONVERGED_HOLD_S = 10.0  # s: ... for at least this long
DIVERGED_M, DIVERGED_FOR_S = 1.0, 10.0  # a divergence: the error above 1 m for more than 10 s ...
FLAGGED_WITHIN_S = 10.0  # ... which a health alarm must flag within 10 s of its start
RECOVERED_M, RECOVERED_HOLD_S = 0.2, 10.0  # recovered from a fault: below 0.2 m, and staying for 10 s


@dataclass(frozen=True)
class Scores:
    """``metrics`` (JSON-ready numbers), the ``truth`` matched to the scored estimate epochs (in the truth's
    frame, in the estimate's dimension) and per-epoch ``series`` for figures: ``t``, ``error`` (K, d) in the
    coordinates ``labels``, ``sigma`` (K, d) and ``nees`` (K,) where the frames agree, ``distance`` (K,)."""

    metrics: dict
    truth: Trajectory
    series: dict = field(default_factory=dict)


def error_labels(kind: str) -> tuple[str, ...]:
    """The error coordinates of a kind, in the order of its covariance."""
    return {
        "pose2": ("x", "y", "theta"),
        "pose3": ("x", "y", "z", "rx", "ry", "rz"),
        "position2": ("x", "y"),
        "position3": ("x", "y", "z"),
    }[kind]


def to_dimension(traj: Trajectory, kind: str) -> Trajectory:
    """``traj`` in a kind's dimension: planar kinds keep x, y (z = 0) and, for poses, the yaw alone;
    positions carry identity rotations."""
    if kind == "pose2":
        return Trajectory.from_planar(traj.t, traj.planar)
    if kind == "pose3":
        return traj
    xyz = traj.xyz.copy()
    if kind == "position2":
        xyz[:, 2] = 0.0
    return Trajectory(traj.t, xyz, np.tile([1.0, 0.0, 0.0, 0.0], (len(traj), 1)))


def score(
    est: Trajectory,
    truth: Trajectory,
    kind: str,
    align: str = "none",
    cov: np.ndarray | None = None,
    drift_scores: bool | None = None,
    outages=None,
    loops=None,
    health=None,
) -> Scores | None:
    """Score the estimate ``est`` (in its kind's dimension) against ``truth``; None when no estimate epoch
    falls inside the truth's span. ``cov`` (N, d, d) over ``error_labels(kind)`` gives the NEES (only with
    ``align="none"``); for ``pose3`` the rotation part is the right perturbation R = R_est Exp(phi).
    ``drift_scores`` adds the drift figures (default: for ``origin`` alignment, odometry's); ``outages``
    [[t0, t1], ...] [s] the errors through those aiding outages (``outage_errors``); ``loops`` (K, 2) pairs of
    estimate indices reported as loops, their precision and recall; ``health`` {alarms, faults} a health
    monitor's alarms and the faults injected (``health_scores``)."""
    if kind not in KINDS:
        raise InputError(f"kind must be one of {KINDS}, got {kind!r}")
    if align not in METHODS:
        raise InputError(f"align must be one of {METHODS}, got {align!r}")
    inside = truth.covers(est.t)
    if not np.any(inside):
        return None
    est = to_dimension(est[inside], kind)
    ref = to_dimension(truth.interpolate(est.t), kind)
    try:
        aligned, alignment = align_trajectories(ref, est, align)
    except GeometryError:  # too few or collinear poses: the frame cannot be fitted
        return None
    delta = aligned.xyz - ref.xyz
    dist = np.linalg.norm(delta, axis=1)
    metrics = {
        "ate_rmse_m": _rms(dist),
        "ate_max_m": float(np.max(dist)),
        "ate_alignment": align,
        "T_truth_estimate": alignment.matrix.tolist(),
        "matched": len(est),
        "coverage": _coverage(est.t, truth.t),
    }
    error = delta[:, : 2 if kind.endswith("2") else 3]
    if kind == "pose2":
        heading = wrap(aligned.planar[:, 2] - ref.planar[:, 2])
        metrics["heading_rmse_rad"] = _rms(heading)
        error = np.column_stack([error, heading])
    elif kind == "pose3":
        metrics["rotation_rmse_rad"] = _rms(rotation_angles(ref.quat, aligned.quat))
        phi = (
            Rotation.from_quat(ref.quat, scalar_first=True).inv()
            * Rotation.from_quat(aligned.quat, scalar_first=True)
        ).as_rotvec()
        error = np.column_stack([error, phi])
    if not kind.endswith("2"):
        horizontal = np.hypot(delta[:, 0], delta[:, 1])
        metrics["horizontal_rmse_m"] = _rms(horizontal)
        metrics["horizontal_p95_m"] = float(np.percentile(horizontal, 95))
        metrics["vertical_rmse_m"] = _rms(delta[:, 2])
        metrics["vertical_mean_m"] = float(np.mean(delta[:, 2]))
    metrics["rpe"] = relative_error(ref, aligned)
    series = {"t": est.t, "error": error, "distance": dist, "labels": error_labels(kind)}
    if align == "none":
        metrics.update(convergence(est.t, dist))
        if cov is not None:
            metrics.update(_consistency(error, np.asarray(cov)[inside], series))
    if align == "origin" if drift_scores is None else drift_scores:
        metrics.update(drift(ref.xyz, dist))
    if align == "origin":
        metrics["rpe_1_frame"] = frame_error(ref, aligned)
        metrics["kitti"] = kitti_error(ref, aligned)
    if outages:
        metrics["outages"] = outage_errors(est.t, delta, outages)
    if align in ("se2", "se3"):
        metrics["rpe_10m"] = mean_relative_error(ref, aligned, 10.0)
    if loops is not None:
        row = np.cumsum(inside) - 1  # index among the scored epochs
        pairs = np.asarray(loops, dtype=np.int64).reshape(-1, 2)
        pairs = row[pairs[np.all(inside[pairs], axis=1)]]
        metrics["loops"] = precision_recall(pairs, ref.planar, est.t)
    if health:
        metrics["health"] = health_scores(est.t, dist, health["alarms"], health["faults"])
    return Scores(metrics, ref, series)


def health_scores(t: np.ndarray, dist: np.ndarray, alarms, faults) -> dict:
    """A health monitor's ``alarms`` [[t0, t1], ...] [s] against the position error ``dist`` at ``t``: each
    divergence (the error above DIVERGED_M for more than DIVERGED_FOR_S) is flagged when an alarm is on at
    some time within FLAGGED_WITHIN_S of its start (``flag_delay_s``: from its start to the alarm's, 0 when
    one was on already); per fault [name, t0, t1], ``recovery_s``: from t1 until the error is below
    RECOVERED_M and stays there RECOVERED_HOLD_S (None: never), and the largest error from t0 until then."""
    above = np.concatenate([[False], dist > DIVERGED_M, [False]]).astype(int)
    starts, ends = np.flatnonzero(np.diff(above) == 1), np.flatnonzero(np.diff(above) == -1) - 1
    out = []
    for i, j in zip(starts, ends, strict=True):
        if t[j] - t[i] <= DIVERGED_FOR_S:
            continue
        a = float(t[i])
        on = [b0 for b0, b1 in alarms if b0 <= a + FLAGGED_WITHIN_S and b1 >= a]
        delay = max(0.0, min(on) - a) if on else None
        out.append({"t0": a, "t1": float(t[j]), "flagged": bool(on), "flag_delay_s": delay})
    recoveries = []
    for name, t0, t1 in faults:
        after = t >= t1
        held = convergence(t[after], dist[after], RECOVERED_M, RECOVERED_HOLD_S)["localized_after_s"]
        recovery = None if held is None else float(t[after][0] - t1 + held)
        since = dist[(t >= t0) & (t <= t1 + (np.inf if recovery is None else recovery))]
        recoveries.append(
            {
                "fault": name,
                "t0": float(t0),
                "t1": float(t1),
                "recovery_s": recovery,
                "max_error_m": float(since.max()) if len(since) else None,
            }
        )
    flagged = sum(d["flagged"] for d in out)
    return {"divergences": len(out), "divergences_flagged": flagged, "intervals": out, "faults": recoveries}


def frame_error(ref: Trajectory, est: Trajectory) -> dict | None:
    """RPE at one frame: for consecutive poses (i, i + 1), E = (Q_i^-1 Q_i+1)^-1 (P_i^-1 P_i+1) with Q the
    reference and P the estimate; the translation error |t_E| [m] and rotation error, the angle of R_E [rad],
    as median and RMSE (``locmap eval rpe --delta 1 --delta-unit frames``). None for fewer than 2 poses."""
    if len(est) < 2:
        return None
    i = np.arange(len(est) - 1)
    t_err, r_err = _segment_errors(ref.matrices, est.matrices, i, i + 1)
    return {
        "pairs": len(i),
        "translation_median_m": float(np.median(t_err)),
        "translation_rmse_m": _rms(t_err),
        "rotation_median_rad": float(np.median(r_err)),
        "rotation_rmse_rad": _rms(r_err),
    }


def kitti_error(
    ref: Trajectory, est: Trajectory, lengths: tuple[float, ...] = KITTI_LENGTHS_M, step: int = 1
) -> dict | None:
    """The KITTI odometry metric (Geiger, Lenz and Urtasun, CVPR 2012; the devkit's evaluate_odometry):
    from every ``step``-th frame i and for each length L, j is the first frame whose reference path from i
    exceeds L; with E as in ``frame_error`` the segment's translation error is |t_E| / L and its rotation
    error angle(R_E) / L [rad/m], averaged over all segments (``translation_error``, a fraction of the
    length) and per length (``by_length``). None when the path is shorter than every length."""
    dist = ref.distances
    Q, P = ref.matrices, est.matrices
    by_length, t_all, r_all = {}, [], []
    for length in lengths:
        i = np.arange(0, len(ref), int(step))
        j = np.searchsorted(dist, dist[i] + length, side="right")  # first frame beyond i's path + L
        i, j = i[j < len(ref)], j[j < len(ref)]
        if len(i) == 0:
            continue
        t_err, r_err = _segment_errors(Q, P, i, j)
        t_all.append(t_err / length)
        r_all.append(r_err / length)
        by_length[f"{length:g}"] = {
            "segments": len(i),
            "translation_error": float(np.mean(t_err / length)),
            "rotation_error_rad_per_m": float(np.mean(r_err / length)),
        }
    if not t_all:
        return None
    return {
        "lengths_m": list(lengths),
        "segments": int(sum(len(t) for t in t_all)),
        "translation_error": float(np.mean(np.concatenate(t_all))),
        "rotation_error_rad_per_m": float(np.mean(np.concatenate(r_all))),
        "by_length": by_length,
    }


def _segment_errors(Q: np.ndarray, P: np.ndarray, i: np.ndarray, j: np.ndarray):
    """|t_E| [m] and angle(R_E) [rad] of E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j) for 4x4 poses Q, P."""
    inv = np.linalg.inv
    E = inv(inv(Q[i]) @ Q[j]) @ (inv(P[i]) @ P[j])
    cos = 0.5 * (np.trace(E[:, :3, :3], axis1=1, axis2=2) - 1.0)
    return np.linalg.norm(E[:, :3, 3], axis=1), np.arccos(np.clip(cos, -1.0, 1.0))


def relative_error(ref: Trajectory, est: Trajectory, delta_m: float = RPE_DELTA_M) -> dict | None:
    """RPE translation RMSE [m] over consecutive pose pairs ``delta_m`` of the estimate's travel apart
    (``locmap eval rpe --delta 1 --delta-unit m``); None when the path is shorter."""
    pairs = pairs_by_path(est.distances, delta_m)
    if len(pairs) == 0:
        return None
    i, j = pairs.T
    r_ref = Rotation.from_quat(ref.quat[i], scalar_first=True)
    r_est = Rotation.from_quat(est.quat[i], scalar_first=True)
    d = r_est.apply(est.xyz[j] - est.xyz[i], inverse=True) - r_ref.apply(
        ref.xyz[j] - ref.xyz[i], inverse=True
    )
    return {
        "delta": delta_m,
        "delta_unit": "m",
        "pairs": len(pairs),
        "rmse_m": _rms(np.linalg.norm(d, axis=1)),
    }


def mean_relative_error(ref: Trajectory, est: Trajectory, delta_m: float) -> dict | None:
    """Mean translation [m] and rotation [rad] errors of E (``frame_error``) over the pairs (i, j), j the
    first pose whose reference path from i reaches ``delta_m`` [m], for every i; None when
    the path is shorter."""
    dist = ref.distances
    i = np.arange(len(ref))
    j = np.searchsorted(dist, dist + delta_m, side="left")
    i, j = i[j < len(ref)], j[j < len(ref)]
    if len(i) == 0:
        return None
    t_err, r_err = _segment_errors(ref.matrices, est.matrices, i, j)
    return {
        "delta_m": delta_m,
        "pairs": len(i),
        "translation_mean_m": float(np.mean(t_err)),
        "rotation_mean_rad": float(np.mean(r_err)),
    }


def drift(ref_xyz: np.ndarray, dist: np.ndarray) -> dict:
    """Dead-reckoning drift: the final position error [m], the reference path length [m] and the final error
    per 100 m travelled (None over no travel)."""
    length = float(np.sum(np.linalg.norm(np.diff(ref_xyz, axis=0), axis=1)))
    return {
        "final_position_error_m": float(dist[-1]),
        "reference_path_length_m": length,
        "error_per_100m": float(100.0 * dist[-1] / length) if length > 0 else None,
    }


def holdout_errors(predicted, fixes) -> dict:
    """The estimate against position fixes withheld from it: ``predicted`` (M, 3) the estimated positions of
    the receiver at the withheld fixes ``fixes`` (M, 3) [m, same frame]. 3-D, horizontal and vertical RMSE
    and the mean vertical offset; the fixes' own error is in these numbers (it is not a ground truth)."""
    d = np.asarray(predicted, dtype=float) - np.asarray(fixes, dtype=float)
    if d.ndim != 2 or d.shape[1] != 3:
        raise InputError(f"holdout predicted and fixes must be (M, 3), got {d.shape}")
    return {
        "holdout_fixes": int(d.shape[0]),
        "holdout_rmse_m": _rms(np.linalg.norm(d, axis=1)),
        "holdout_horizontal_rmse_m": _rms(np.hypot(d[:, 0], d[:, 1])),
        "holdout_vertical_rmse_m": _rms(d[:, 2]),
        "holdout_vertical_mean_m": float(np.mean(d[:, 2])) if len(d) else None,
    }


def outage_errors(t: np.ndarray, delta: np.ndarray, windows) -> list[dict]:
    """Per aiding outage [t0, t1] [s]: the horizontal error (of ``delta`` (N, 2+) estimate - truth at ``t``)
    at the outage's end, interpolated at t1 (``end_error_m``), at its start, interpolated at t0
    (``start_error_m``), and the worst of those and the epochs inside it (``max_error_m``); None where the
    scored epochs do not reach the window."""
    horizontal = np.hypot(delta[:, 0], delta[:, 1])
    out = []
    for t0, t1 in windows:
        t0, t1 = float(t0), float(t1)
        if not t1 > t0:
            raise InputError(f"outage windows must be [t0, t1] with t1 > t0, got {[t0, t1]}")
        at = lambda s: float(np.interp(s, t, horizontal)) if t[0] <= s <= t[-1] else None  # noqa: E731
        start, end = at(t0), at(t1)
        ends = [e for e in (start, end) if e is not None]
        seen = np.concatenate([horizontal[(t >= t0) & (t <= t1)], ends])
        worst = float(np.max(seen)) if len(seen) else None
        out.append(
            {
                "t0": t0,
                "t1": t1,
                "duration_s": t1 - t0,
                "start_error_m": start,
                "end_error_m": end,
                "max_error_m": worst,
            }
        )
    return out


def convergence(
    t: np.ndarray, dist: np.ndarray, radius: float = CONVERGED_RADIUS_M, hold: float = CONVERGED_HOLD_S
) -> dict:
    """Seconds from the first scored epoch until the position error ``dist`` stays within ``radius`` to the
    end (``converged_after_s``; None when the last epoch is outside) and until it first stays within it for
    ``hold`` seconds (``localized_after_s``, global localization: a later excursion does not count)."""
    bad = np.flatnonzero(dist > radius)
    t_bad = np.append(t[bad], np.inf)
    next_bad = t_bad[np.searchsorted(t[bad], t, side="left")]
    held = np.flatnonzero((dist <= radius) & ((next_bad - t >= hold) | (next_bad == np.inf)))
    localized = float(t[held[0]] - t[0]) if held.size else None
    if bad.size == 0:
        converged = 0.0
    elif bad[-1] == dist.size - 1:
        converged = None
    else:
        converged = float(t[bad[-1] + 1] - t[0])
    return {"converged_after_s": converged, "localized_after_s": localized}


def score_landmarks(est: LandmarkMap, surveyed: LandmarkMap) -> dict:
    """Map error after the SE(2) fit of the estimated landmarks onto the surveyed ones with the same ids:
    ``landmark_rmse_m``, ``landmarks_scored``, ``landmark_errors_m`` by id and ``T_truth_map`` (4x4); empty
    when fewer than two landmarks match."""
    rows = surveyed.index(est.ids) if len(est) else np.zeros(0, dtype=np.int64)
    ok = rows >= 0
    if np.count_nonzero(ok) < 2:
        return {}
    src = _xy0(est.xy[ok])
    dst = _xy0(surveyed.xy[rows[ok]])
    try:
        R, t = se2_alignment(src, dst)
    except GeometryError:
        return {}
    err = np.hypot(*(src @ R.T + t - dst)[:, :2].T)
    return {
        "landmark_rmse_m": _rms(err),
        "landmarks_scored": int(np.count_nonzero(ok)),
        "landmark_errors_m": {str(int(i)): round(float(e), 4) for i, e in zip(est.ids[ok], err, strict=True)},
        "T_truth_map": Alignment("se2", R, t).matrix.tolist(),
    }


def score_against_fixes(
    t: np.ndarray,
    xy: np.ndarray,
    fix_t: np.ndarray,
    fix_xy: np.ndarray,
    outlier_m: float = 10.0,
    align_distance_m: float | None = None,
) -> tuple[dict, dict]:
    """Planar position error against intermittent position fixes (GPS) where there is no ground truth.

    The estimate positions ``xy`` (N, 2) at ``t`` are interpolated at the fix times inside their span. With
    ``align_distance_m`` (odometry) the SE(2) fit uses only the fixes within the first that many metres of
    travel and every fix is scored (the error is the drift); otherwise the fit is refitted three times
    without fixes farther than ``outlier_m``, which are dropped. Returns (metrics ``gnss_*``, series).
    """
    keep = (fix_t >= t[0]) & (fix_t <= t[-1])
    if np.count_nonzero(keep) < 3:
        return {}, {}
    ft, fixes = fix_t[keep], _xy0(fix_xy[keep])
    est = _xy0(np.column_stack([np.interp(ft, t, xy[:, 0]), np.interp(ft, t, xy[:, 1])]))
    if align_distance_m is not None:
        travelled = np.interp(ft, t, np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))]))
        fit = travelled <= align_distance_m
        if np.count_nonzero(fit) < 3:
            return {}, {}
        R, tr = se2_alignment(est[fit], fixes[fit])
        err = np.hypot(*(est @ R.T + tr - fixes)[:, :2].T)
        good = np.ones(len(err), dtype=bool)
    else:
        good = np.ones(len(fixes), dtype=bool)
        for _ in range(3):
            R, tr = se2_alignment(est[good], fixes[good])
            err = np.hypot(*(est @ R.T + tr - fixes)[:, :2].T)
            good = err <= outlier_m
            if np.count_nonzero(good) < 3:
                return {}, {}
    metrics = {
        "gnss_rmse_m": _rms(err[good]),
        "gnss_fixes_scored": int(np.count_nonzero(good)),
        "gnss_fixes_dropped": int(np.count_nonzero(~good)),
        "gnss_alignment": "se2 (first metres)" if align_distance_m is not None else "se2",
        "T_gnss_estimate": Alignment("se2", R, tr).matrix.tolist(),
    }
    if align_distance_m is not None:
        metrics.update(drift(fixes[good], err[good]))
    series = {"t": ft[good], "distance": err[good], "fixes": fixes[good, :2], "R": R, "t_xy": tr}
    return metrics, series


def verdicts(metrics: dict, nis: np.ndarray | None = None, nis_dof: int = 2) -> dict:
    """Words on how good a run is, next to its numbers: NEES against its 95% band, the 3-sigma coverage,
    and the median NIS of ``nis`` (innovations of ``nis_dof``, gated or not: the median hardly moves when the
    gate drops the top percent) against the 95% band of the median of as many chi-square draws."""
    out = {}
    if "nees_mean" in metrics:
        lo, hi = metrics["nees_band_95"]
        m = metrics["nees_mean"]
        word = "consistent" if lo <= m <= hi else "overconfident" if m > hi else "underconfident"
        out["nees"] = f"{word}: mean NEES {m:.3g} against its 95% band [{lo:.3g}, {hi:.3g}]"
        c = metrics["three_sigma_coverage"]
        word = "as expected" if c >= 0.99 else "too few"
        out["three_sigma"] = f"{word}: {100 * c:.1f}% of epochs inside the 3-sigma bounds (consistent: 99.7%)"
    if nis is not None and len(nis):
        n = len(nis)
        q = 1.96 * 0.5 / np.sqrt(n)
        lo, hi = 2.0 * gammaincinv(0.5 * nis_dof, [max(0.5 - q, 0.0), min(0.5 + q, 1.0)])  # chi2.ppf
        med = float(np.median(nis))
        word = (
            "consistent"
            if lo <= med <= hi
            else "innovations too large"
            if med > hi
            else "innovations too small"
        )
        out["nis"] = (
            f"{word}: median NIS {med:.3g} over {n} readings against its 95% band [{lo:.3g}, {hi:.3g}]"
        )
    return out


def _consistency(error: np.ndarray, cov: np.ndarray, series: dict) -> dict:
    """NEES at the epochs whose covariance is positive definite, its 95% band, and the 3-sigma coverage."""
    d = error.shape[1]
    if cov.shape[1:] != (d, d):
        raise InputError(f"cov must be (N, {d}, {d}) over the error coordinates, got {cov.shape}")
    nees = np.full(len(error), np.nan)
    finite = np.all(np.isfinite(cov), axis=(1, 2))
    definite = np.zeros(len(error), dtype=bool)
    if np.any(finite):
        definite[finite] = np.all(np.linalg.eigvalsh(cov[finite]) > 0.0, axis=1)
    sigma = np.sqrt(np.maximum(np.einsum("nii->ni", cov), 0.0))  # NaN where the covariance is
    series.update(sigma=sigma, nees=nees)
    if not np.any(definite):
        return {}
    e = error[definite]
    nees[definite] = np.einsum("ni,ni->n", e, np.linalg.solve(cov[definite], e[..., None])[..., 0])
    v = nees[definite]
    lo, hi = chi2_interval(d, len(v), 0.95)
    within = np.all(np.abs(e) <= 3.0 * sigma[definite], axis=1)
    return {
        "nees_mean": float(np.mean(v)),
        "nees_dof": d,
        "nees_band_95": [lo, hi],
        "nees_within_95": float(fraction_within(v, d, 0.95)),
        "three_sigma_coverage": float(np.mean(within)),
    }


def _coverage(t_est: np.ndarray, t_truth: np.ndarray) -> float:
    span = float(t_truth[-1] - t_truth[0])
    if span <= 0.0:
        return 1.0
    return float(np.clip((t_est[-1] - t_est[0]) / span, 0.0, 1.0))


def _xy0(xy: np.ndarray) -> np.ndarray:
    xy = np.asarray(xy, dtype=float)
    return np.column_stack([xy[:, 0], xy[:, 1], np.zeros(len(xy))])


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def score_map(grid, scan_t, ranges, angles, truth: Trajectory, T_truth_estimate=None, *, max_range: float,
              threshold: float = 0.65) -> dict:  # fmt: skip
    """``map_agreement`` and ``map_coverage`` of an occupancy ``grid`` against the scans ``ranges`` (N, B)
    at ``angles`` (B,) taken at times ``scan_t`` (N,) inside the truth's span from its interpolated poses,
    moved into the estimate's frame by the inverse of ``T_truth_estimate`` (the trajectory's alignment)."""
    inside = truth.covers(np.asarray(scan_t, dtype=float))
    poses = truth.interpolate(np.asarray(scan_t)[inside]).planar
    T = np.linalg.inv(planar_transform(T_truth_estimate))
    scores = map_agreement(grid, poses, np.asarray(ranges)[inside], angles, T, max_range=max_range,
                           threshold=threshold)  # fmt: skip
    return scores.metrics()
