"""Canadian Planetary Emulation rover, run 3 (Lamarre et al., IJRR 2020): IMU, GNSS receiver, reference pose.

Files (``imu_gnss/canadian_planetary_run3``):

- ``imu_planetary.mat``, struct ``imu_planetary``: ``t`` [s from 0], ``fb`` specific force [m/s^2] and ``wb``
  angular rate [rad/s] at 200 Hz, in the IMU's own axes (z reads -g at rest: it points down). Stream ``imu``
  (``accel``, ``gyro``). Its clock is unknown: the stream is stamped ``t`` + the first receiver fix's time,
  a provisional placement (``metadata["imu_clock"]``); estimate the true offset from the data
  (``locmap.inertial.calibration``) and shift the stream.
- ``gps-latlong.txt``: the receiver's fixes, UNIX time, latitude and longitude [deg], altitude [m], about
  20 Hz. Stream ``gnss``: ``lat``, ``lon`` [rad], ``h`` [m] and ``xyz`` [m] in the recording's ENU frame,
  whose origin is the first fix (``metadata["enu_origin"]`` = lat, lon [rad], h [m]).
- ``gnss_planetary.mat``: not a receiver's output but the reference pose plus about 5 m of white noise,
  made by the project this file comes from; velocity NED is the reference differenced. Stream
  ``gnss_synthetic`` (``lat``, ``lon``, ``h``, ``xyz``, ``vel`` ENU), stamped ``t`` + the first reference
  pose's time (it spans the reference's 361.85 s); a labelled extra, never a substitute for ``gnss``.
- ``global-pose-utm.txt``: the reference pose of ``base_link``, UNIX time, UTM 18T easting, northing, height
  [m] and a quaternion qx qy qz qw in the UTM grid frame. It becomes ``groundtruth`` in the ENU frame through
  the map fitted on the receiver's fixes, given in both systems (``gps-utm18t.txt`` and ``gps-latlong.txt``):
  an affine (E, N, h) -> ENU by least squares, exact to ``metadata["utm_fit"]["rms_m"]`` over the run's area;
  its rotation part (the grid convergence, about 1.15 deg) turns the orientations from grid to true north.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.io

from ...errors import FormatError
from ...geometry import so3, wgs84
from ..recording import Recording, Stream
from ..trajectory import Trajectory

__all__ = ["is_planetary_folder", "load_planetary"]

IMU_FILE = "imu_planetary.mat"
GNSS_FILE = "gps-latlong.txt"
UTM_FILE = "gps-utm18t.txt"
SYNTHETIC_FILE = "gnss_planetary.mat"
POSE_FILE = "global-pose-utm.txt"


def is_planetary_folder(path) -> bool:
    """Whether ``path`` is a folder with the rover's IMU .mat and receiver fixes."""
    path = Path(path)
    return path.is_dir() and (path / IMU_FILE).is_file() and (path / GNSS_FILE).is_file()


def load_planetary(folder) -> Recording:
    """The run as a Recording (module docstring for the streams, frames and clocks)."""
    folder = Path(folder)
    fixes = _read_rows(folder / GNSS_FILE, 4)
    t_fix, lat, lon, h = fixes[:, 0], np.radians(fixes[:, 1]), np.radians(fixes[:, 2]), fixes[:, 3]
    origin = (float(lat[0]), float(lon[0]), float(h[0]))
    enu = _enu(lat, lon, h, origin)
    streams = {"gnss": Stream(t_fix, {"lat": lat, "lon": lon, "h": h, "xyz": enu})}

    imu = _mat_struct(folder / IMU_FILE, "imu_planetary", ("t", "fb", "wb"))
    t_imu = _column(imu, "t", folder / IMU_FILE, 1)
    accel = _column(imu, "fb", folder / IMU_FILE, 3, len(t_imu))
    gyro = _column(imu, "wb", folder / IMU_FILE, 3, len(t_imu))
    streams["imu"] = Stream(t_imu + t_fix[0], {"accel": accel, "gyro": gyro})

    metadata = {
        "name": "planetary3",
        "source": "Canadian Planetary Emulation Terrain, run 3 (Lamarre, Limoyo, Maric, Kelly, IJRR 2020)",
        "frame": "ENU about enu_origin [m]; headings against true north",
        "enu_origin": origin,
        "imu_clock": (
            "unknown: the .mat time starts at 0; stamped .mat t + the first receiver fix's time "
            f"({t_fix[0]:.3f} s), a provisional placement to be estimated from the data"
        ),
        "imu_axes": "the IMU's own (z down at rest); the mounting on base_link is unknown",
        "imu_rate_hz": float(np.asarray(imu.freq)) if hasattr(imu, "freq") else None,
    }
    groundtruth = None
    if (folder / POSE_FILE).is_file() and (folder / UTM_FILE).is_file():
        utm = _read_rows(folder / UTM_FILE, 4)
        if utm.shape[0] != fixes.shape[0] or np.any(np.abs(utm[:, 0] - t_fix) > 1e-6):
            raise FormatError(folder / UTM_FILE, None, f"its rows must be the fixes of {GNSS_FILE}, in order")
        A, b, rms = _fit_affine(np.column_stack([utm[:, 1:3], utm[:, 3]]), enu)
        U, _, Vt = np.linalg.svd(A)
        R_enu_utm = U @ Vt
        pose = _read_rows(folder / POSE_FILE, 8)
        xyz = pose[:, 1:4] @ A.T + b
        quat_utm = np.column_stack([pose[:, 7], pose[:, 4:7]])  # qx qy qz qw -> w x y z
        quat = so3.matrix_to_quat(R_enu_utm @ so3.quat_to_matrix(quat_utm))
        groundtruth = Trajectory(pose[:, 0], xyz, quat)
        convergence = float(np.degrees(np.arctan2(R_enu_utm[1, 0], R_enu_utm[0, 0])))
        metadata["utm_fit"] = {
            "rms_m": rms,
            "rotation_deg": convergence,
            "scale": float(np.linalg.det(A[:2, :2]) ** 0.5),
        }
        metadata["groundtruth"] = f"{POSE_FILE}: base_link pose, UTM 18T mapped to ENU (utm_fit)"
    if (folder / SYNTHETIC_FILE).is_file():
        syn = _mat_struct(folder / SYNTHETIC_FILE, "gnss_planetary", ("t", "lat", "lon", "h", "vel"))
        path = folder / SYNTHETIC_FILE
        ts = _column(syn, "t", path, 1)
        slat, slon, sh = (_column(syn, k, path, 1, len(ts)) for k in ("lat", "lon", "h"))
        vel_ned = _column(syn, "vel", path, 3, len(ts))
        t0 = groundtruth.t[0] if groundtruth is not None else t_fix[0]
        streams["gnss_synthetic"] = Stream(
            ts + t0,
            {
                "lat": slat,
                "lon": slon,
                "h": sh,
                "xyz": _enu(slat, slon, sh, origin),
                "vel": vel_ned[:, [1, 0, 2]] * [1, 1, -1],
            },
        )
        metadata["gnss_synthetic"] = (
            "NOT a receiver: the reference pose plus ~5 m white noise (and its differenced velocity), "
            "stamped .mat t + the first reference pose's time"
        )
        if hasattr(syn, "larm"):
            metadata["synthetic_lever_arm_m"] = [float(x) for x in np.ravel(syn.larm)]
    return Recording("planetary3", streams, groundtruth=groundtruth, metadata=metadata)


def _enu(lat, lon, h, origin):
    return wgs84.ecef_to_enu(wgs84.geodetic_to_ecef(lat, lon, h), *origin)


def _fit_affine(src, dst):
    """Least-squares affine dst = A src + b over paired rows (N, 3); returns A, b and the RMS residual [m]."""
    X = np.column_stack([src - src.mean(0), np.ones(len(src))])
    coef, *_ = np.linalg.lstsq(X, dst, rcond=None)
    A = coef[:3].T
    b = coef[3] - A @ src.mean(0)
    rms = float(np.sqrt(np.mean(np.sum((src @ A.T + b - dst) ** 2, axis=1))))
    return A, b, rms


def _read_rows(path: Path, columns: int) -> np.ndarray:
    """Comma-separated numbers, ``columns`` a row, skipping ``#`` lines; FormatError naming the bad line."""
    rows = []
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as e:
        raise FormatError(path, None, f"cannot read: {e.strerror}") from None
    for i, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split(",")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise FormatError(
                path, i, f"expected {columns} comma-separated numbers, got {s[:60]!r}"
            ) from None
        if len(values) != columns or not all(np.isfinite(values)):
            raise FormatError(path, i, f"expected {columns} finite numbers, got {len(values)} fields")
        rows.append(values)
    if not rows:
        raise FormatError(path, None, "no data rows")
    a = np.array(rows)
    if np.any(np.diff(a[:, 0]) < 0):
        bad = int(np.flatnonzero(np.diff(a[:, 0]) < 0)[0])
        raise FormatError(path, None, f"times must not decrease (data row {bad + 2})")
    return a


def _mat_struct(path: Path, name: str, fields: tuple[str, ...]):
    try:
        mat = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
    except (OSError, ValueError, TypeError) as e:
        raise FormatError(path, None, f"not a readable MATLAB file ({e})") from None
    if name not in mat:
        raise FormatError(path, None, f"no struct {name!r}")
    s = mat[name]
    missing = [f for f in fields if not hasattr(s, f)]
    if missing:
        raise FormatError(path, None, f"struct {name!r} lacks fields {missing}")
    return s


def _column(s, field: str, path: Path, width: int, rows: int | None = None) -> np.ndarray:
    a = np.asarray(getattr(s, field), dtype=float)
    shape_ok = a.ndim == 1 if width == 1 else (a.ndim == 2 and a.shape[1] == width)
    if not shape_ok or (rows is not None and a.shape[0] != rows) or not np.all(np.isfinite(a)):
        want = f"({rows if rows is not None else 'N'},{'' if width == 1 else f' {width}'})"
        raise FormatError(path, None, f"field {field!r} must be a finite {want} array, got shape {a.shape}")
    return a
