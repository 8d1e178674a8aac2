"""Trajectory error metrics: absolute (APE/ATE) and relative (RPE) translation errors, heading errors.

The rules follow evo (github.com/MichaelGrupp/evo), so that the numbers agree with it: association by nearest
timestamp, alignment on positions, the APE translation part ||p_est - p_ref|| and the RPE translation part of
E_ij = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j) for reference poses Q and estimated poses P, pairs chosen on the estimate.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .._checks import as_vector
from ..data.formats.trajectory_file import read_trajectory
from ..data.trajectory import Trajectory, associate
from ..errors import InputError, SettingsError
from ..geometry.angles import wrap
from .align import METHODS, Alignment
from .align import align as align_trajectories

__all__ = [
    "DELTA_UNITS",
    "ErrorResult",
    "FORMATS",
    "KINDS",
    "ape",
    "evaluate",
    "heading_errors",
    "pairs_by_frames",
    "pairs_by_path",
    "rotation_angles",
    "rotation_errors",
    "rpe",
    "statistics",
]

DELTA_UNITS = ("frames", "m")
KINDS = ("ape", "rpe")
FORMATS = ("auto", "tum", "kitti")
# evo's pose relations (its -r values) and the unit of each error
RELATIONS = {"trans_part": "m", "rot_part": "", "angle_deg": "deg", "angle_rad": "rad", "full": ""}


@dataclass(frozen=True)
class ErrorResult:
    """Per-pose (APE) or per-pair (RPE) errors ``(K,)``, the reference time of each ``t`` (K,) [s],
    their ``stats`` (see ``statistics``), the ``alignment`` applied to the estimate, and the matched ``ref``
    and aligned ``est`` trajectories the errors come from."""

    errors: np.ndarray
    t: np.ndarray
    stats: dict
    alignment: Alignment
    ref: Trajectory | None = None
    est: Trajectory | None = None


def ape(
    ref: Trajectory,
    est: Trajectory,
    align: str = "none",
    max_diff: float = 0.01,
    n_to_align: int | None = None,
    relation: str = "trans_part",
    offset: float = 0.0,
) -> ErrorResult:
    """Absolute pose error after association (within ``max_diff`` [s], ``offset`` [s] added to ``est``'s
    times) and alignment (on the first ``n_to_align`` poses when given; see ``align``).

    ``relation`` picks evo's pose relation of E_i = Q_i^-1 P_i: ``trans_part`` ||p_est,i - p_ref,i|| [m]
    (the default), ``rot_part`` ||R(E_i) - I||_F, ``angle_deg``/``angle_rad`` the angle of R(E_i),
    ``full`` ||E_i - I||_F. Equals evo's APE (``evo_ape -r``, ``--align`` / ``--correct_scale``).
    """
    _check_relation(relation)
    ref, est = associate(ref, est, max_diff, offset)
    est, alignment = align_trajectories(ref, est, align, n_to_align)
    if relation == "trans_part":
        errors = np.linalg.norm(est.xyz - ref.xyz, axis=1)
    else:
        errors = _relation_errors(np.linalg.inv(ref.matrices) @ est.matrices, relation)
    return ErrorResult(errors, ref.t, statistics(errors), alignment, ref, est)


def rpe(
    ref: Trajectory,
    est: Trajectory,
    delta: float = 1,
    delta_unit: str = "frames",
    align: str = "none",
    all_pairs: bool = False,
    max_diff: float = 0.01,
    rel_tol: float = 0.1,
    n_to_align: int | None = None,
    relation: str = "trans_part",
    offset: float = 0.0,
) -> ErrorResult:
    """Relative pose error over pose pairs (i, j) a ``delta`` apart, after association and alignment.

    The error of a pair is the translation of E_ij = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j), whose norm is
    ||R_Pi^T (p_j - p_i) - R_Qi^T (q_j - q_i)|| (the rotation of Q_i^-1 Q_j drops out of the norm).
    Pairs are chosen on the (aligned) estimate by ``pairs_by_frames`` or ``pairs_by_path``; ``rel_tol`` is the
    relative tolerance on the path distance with ``all_pairs`` in metres. ``t`` holds the reference time of j.
    ``relation`` and ``offset`` as in ``ape``, on E_ij.
    """
    if delta_unit not in DELTA_UNITS:
        raise InputError(f"delta_unit must be one of {DELTA_UNITS}, got {delta_unit!r}")
    _check_relation(relation)
    ref, est = associate(ref, est, max_diff, offset)
    est, alignment = align_trajectories(ref, est, align, n_to_align)
    if delta_unit == "frames":
        pairs = pairs_by_frames(len(est), delta, all_pairs)
    else:
        pairs = pairs_by_path(est.distances, delta, delta * rel_tol, all_pairs)
    if len(pairs) == 0:
        raise InputError(f"delta = {delta} {delta_unit} leaves no pose pairs in {len(est)} matched poses")
    i, j = pairs.T
    if relation == "trans_part":
        d_ref = _rotate_into(ref.quat[i], ref.xyz[j] - ref.xyz[i])
        d_est = _rotate_into(est.quat[i], est.xyz[j] - est.xyz[i])
        errors = np.linalg.norm(d_est - d_ref, axis=1)
    else:
        Q, P = ref.matrices, est.matrices
        inv = np.linalg.inv
        errors = _relation_errors(inv(inv(Q[i]) @ Q[j]) @ (inv(P[i]) @ P[j]), relation)
    return ErrorResult(errors, ref.t[j], statistics(errors), alignment, ref, est)


def heading_errors(
    ref: Trajectory, est: Trajectory, align: str = "none", max_diff: float = 0.01
) -> ErrorResult:
    """Signed heading errors [rad], wrap(yaw_est - yaw_ref) in [-pi, pi), after association and alignment.

    For planar pipelines: yaw is the heading of ``Trajectory.planar``; use ``align="se2"`` for an estimate
    in its own odometry frame.
    """
    ref, est = associate(ref, est, max_diff)
    est, alignment = align_trajectories(ref, est, align)
    errors = wrap(est.planar[:, 2] - ref.planar[:, 2])
    return ErrorResult(errors, ref.t, statistics(errors), alignment)


def rotation_errors(
    ref: Trajectory, est: Trajectory, align: str = "none", max_diff: float = 0.01
) -> ErrorResult:
    """Rotation errors [rad], the angle of R_ref^T R_est in [0, pi], after association and alignment.

    Equals evo's APE with the rotation angle part (``--pose_relation angle_rad``).
    """
    ref, est = associate(ref, est, max_diff)
    est, alignment = align_trajectories(ref, est, align)
    errors = rotation_angles(ref.quat, est.quat)
    return ErrorResult(errors, ref.t, statistics(errors), alignment)


def rotation_angles(q_ref, q_est) -> np.ndarray:
    """The angle [rad] of R_ref^T R_est for unit quaternions [w, x, y, z] (K, 4) of each."""
    rel = Rotation.from_quat(q_ref, scalar_first=True).inv() * Rotation.from_quat(q_est, scalar_first=True)
    return rel.magnitude()


def statistics(errors) -> dict:
    """rmse, mean, median, std (population, as evo), min and max of ``errors`` (K,), as floats."""
    e = as_vector(errors, "errors")
    if e.size == 0:
        raise InputError("errors is empty: no statistics")
    return {
        "rmse": float(np.sqrt(np.mean(e * e))),
        "mean": float(np.mean(e)),
        "median": float(np.median(e)),
        "std": float(np.std(e)),
        "min": float(np.min(e)),
        "max": float(np.max(e)),
    }


def pairs_by_frames(n: int, delta: int, all_pairs: bool = False) -> np.ndarray:
    """Index pairs (K, 2) ``delta`` frames apart among ``n`` poses, as evo chooses them.

    Consecutive (default): (0, d), (d, 2d), ...; ``all_pairs``: (i, i + d) for every i.
    """
    if isinstance(delta, bool) or not isinstance(delta, numbers.Real) or delta != int(delta) or delta < 1:
        raise InputError(f"delta in frames must be a positive integer, got {delta!r}")
    delta = int(delta)
    if all_pairs:
        i = np.arange(max(n - delta, 0))
        return np.column_stack([i, i + delta])
    ids = np.arange(0, n, delta)
    return np.column_stack([ids[:-1], ids[1:]])


def pairs_by_path(distances, delta: float, tol: float = 0.0, all_pairs: bool = False) -> np.ndarray:
    """Index pairs (K, 2) about ``delta`` [m] of travel apart, from cumulative ``distances`` (N,), as evo.

    Consecutive (default): from pose 0, the next pose once the path since the last chosen pose reaches
    ``delta``, and so on. ``all_pairs``: for each i, the first j > i whose path from i is nearest to
    ``delta``, kept if it is within ``tol`` [m] of it.
    """
    if not isinstance(delta, numbers.Real) or not np.isfinite(delta) or delta <= 0:
        raise InputError(f"delta in metres must be a positive number, got {delta!r}")
    cum = np.asarray(distances, dtype=float)
    if all_pairs:
        return _all_pairs_by_path(cum, float(delta), float(tol))
    ids, path = [0], 0.0
    for k, step in enumerate(np.diff(cum).tolist(), start=1):
        path += step
        if path >= delta:
            ids.append(k)
            path = 0.0
    ids = np.asarray(ids)
    return np.column_stack([ids[:-1], ids[1:]])


def evaluate(
    kind: str,
    ref_path,
    est_path,
    fmt: str = "auto",
    align: str = "none",
    delta: float = 1,
    delta_unit: str = "frames",
    max_diff: float = 0.01,
    n_to_align: int | None = None,
    relation: str = "trans_part",
    offset: float = 0.0,
) -> tuple[dict, ErrorResult]:
    """Read two trajectory files (TUM or KITTI, recognized from the files unless ``fmt`` names one; KITTI
    files are timed by frame index) and compute their APE or RPE.

    Returns (summary, ErrorResult): the summary holds the statistics (rmse, mean, median, std, min, max),
    ``sse``, the ``unit`` of the relation and the number of ``matched`` poses (APE) or ``pairs`` (RPE).
    Unknown options raise SettingsError."""
    for name, value, allowed in (
        ("kind", kind, KINDS),
        ("format", fmt, FORMATS),
        ("align", align, METHODS),
        ("delta-unit", delta_unit, DELTA_UNITS),
        ("pose relation", relation, tuple(RELATIONS)),
    ):
        if value not in allowed:
            raise SettingsError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
    ref, est = read_trajectory(ref_path, fmt), read_trajectory(est_path, fmt)
    if kind == "ape":
        result = ape(ref, est, align, max_diff, n_to_align, relation, offset)
    else:
        result = rpe(ref, est, delta, delta_unit, align, False, max_diff, 0.1, n_to_align, relation, offset)
    summary = {
        **result.stats,
        "sse": float(np.sum(result.errors**2)),
        "unit": RELATIONS[relation],
        ("matched" if kind == "ape" else "pairs"): len(result.errors),
    }
    return summary, result


def _check_relation(relation: str) -> None:
    if relation not in RELATIONS:
        raise InputError(f"relation must be one of {', '.join(RELATIONS)}; got {relation!r}")


def _relation_errors(E: np.ndarray, relation: str) -> np.ndarray:
    """The error of each relative pose E (K, 4, 4) under an evo pose relation other than trans_part."""
    if relation == "full":
        return np.linalg.norm(E - np.eye(4), axis=(1, 2))
    if relation == "rot_part":
        return np.linalg.norm(E[:, :3, :3] - np.eye(3), axis=(1, 2))
    angle = Rotation.from_matrix(E[:, :3, :3]).magnitude()
    return np.degrees(angle) if relation == "angle_deg" else angle


def _rotate_into(quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R^T v for rotations R given as quaternions [w, x, y, z] (K, 4) and vectors v (K, 3)."""
    return Rotation.from_quat(quat, scalar_first=True).apply(v, inverse=True)


def _all_pairs_by_path(cum: np.ndarray, delta: float, tol: float) -> np.ndarray:
    n = cum.shape[0]
    if n < 2:
        return np.empty((0, 2), dtype=int)
    i = np.arange(n - 1)
    hi = np.searchsorted(cum, cum[i] + delta, side="left")
    lo = np.maximum(np.searchsorted(cum, cum[np.maximum(hi - 1, 0)], side="left"), i + 1)
    has_hi, has_lo = hi < n, hi - 1 >= i + 1
    d_hi = np.where(has_hi, np.abs(cum[np.minimum(hi, n - 1)] - cum[i] - delta), np.inf)
    d_lo = np.where(has_lo, np.abs(cum[np.minimum(lo, n - 1)] - cum[i] - delta), np.inf)
    j = np.where(d_lo <= d_hi, lo, hi)
    keep = np.minimum(d_lo, d_hi) <= tol
    return np.column_stack([i[keep], j[keep]])
