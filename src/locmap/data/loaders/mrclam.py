"""UTIAS MR.CLAM (Leung, Halpern, Barfoot, Liu, IJRR 30(8), 2011): five robots among fifteen landmarks.

A dataset folder ``MRCLAM_DatasetK`` holds whitespace-separated text files with ``#`` header lines:
``Barcodes.dat`` (subject, barcode), ``Landmark_Groundtruth.dat`` (subject, x, y, x_std, y_std [m]) and per
robot N (1-based) ``RobotN_Odometry.dat`` (time, commanded v [m/s], omega [rad/s]), ``RobotN_Measurement.dat``
(time, barcode, range [m], bearing [rad]) and, in most datasets, ``RobotN_Groundtruth.dat`` (t, x, y, theta).

Subjects 1-5 are the robots, 6-20 the landmarks. A measurement's barcode is mapped to its subject through
``Barcodes.dat``: a landmark's goes to the ``landmarks`` stream, a robot's to the ``robots`` stream (both with
``id`` = subject). Barcodes that ``Barcodes.dat`` does not list are skipped and counted in
``metadata["skipped_barcodes"]`` ({barcode: count}). Every robot's times stay on the dataset's one clock, UNIX
time [s], so the robots of one dataset share it.

The files are read as published; a NaN or an infinity in any of them is a FormatError naming the file and line
(``locmap.data.disk.read_table``). Time stamps out of order by at most 1 s (a logger's glitch: in one run the
first odometry stamp is 0.1 s after the second) are repaired by a stable sort by time, counted in
``metadata["times_repaired"]`` ({file name: stamps}) and reported by a ``TimeOrderWarning``; a jump back of
more than 1 s is a FormatError at its line (``locmap.data.disk.sort_times``).

In Dataset1 the surveyed positions of landmarks 11 and 17 look exchanged:
EKF-SLAM, FastSLAM and graph SLAM on every robot place landmark 11 where 17 is surveyed and 17 where 11 is
(6.0-6.5 m off; with the labels exchanged every landmark is within 0.5 m). The loader does not correct this,
since which file holds the mistake cannot be told from the data; map-error figures on Dataset1 say so.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ...errors import FormatError, SettingsError
from ..disk import check_integers, read_table, sort_times
from ..recording import LandmarkMap, Recording, Stream
from ..trajectory import Trajectory

__all__ = ["ROBOT_SUBJECTS", "is_mrclam_folder", "load_mrclam", "load_mrclam_robot", "mrclam_robots"]

ROBOT_SUBJECTS = range(1, 6)
_ROBOT_FILE = re.compile(r"Robot(\d+)_Odometry\.dat\Z")


def load_mrclam(folder) -> list[Recording]:
    """Every robot of an MR.CLAM dataset folder, one Recording each in robot order, on the dataset's clock."""
    folder = _folder(folder)
    barcodes, landmarks = _read_shared(folder)
    return [_load_robot(folder, n, barcodes, landmarks) for n in mrclam_robots(folder)]


def load_mrclam_robot(folder, robot: int) -> Recording:
    """Robot ``robot`` (1-based) of an MR.CLAM dataset folder."""
    folder = _folder(folder)
    robots = mrclam_robots(folder)
    if robot not in robots:
        raise SettingsError(f"{folder}: no robot {robot!r}; robots there: {', '.join(map(str, robots))}")
    barcodes, landmarks = _read_shared(folder)
    return _load_robot(folder, robot, barcodes, landmarks)


def mrclam_robots(folder) -> list[int]:
    """The robot numbers (1-based) that have an odometry file in ``folder``, ascending."""
    found = (_ROBOT_FILE.match(p.name) for p in Path(folder).iterdir())
    return sorted(int(m.group(1)) for m in found if m)


def is_mrclam_folder(path) -> bool:
    """Whether ``path`` looks like an MR.CLAM dataset folder (Barcodes.dat and some RobotN_Odometry.dat)."""
    path = Path(path)
    return path.is_dir() and (path / "Barcodes.dat").is_file() and bool(mrclam_robots(path))


def _folder(folder) -> Path:
    folder = Path(folder)
    if not folder.is_dir():
        raise SettingsError(f"{folder}: MR.CLAM dataset folder not found")
    for name in ("Barcodes.dat", "Landmark_Groundtruth.dat"):
        if not (folder / name).is_file():
            raise SettingsError(f"{folder}: not an MR.CLAM dataset folder (no {name})")
    if not mrclam_robots(folder):
        raise SettingsError(f"{folder}: not an MR.CLAM dataset folder (no RobotN_Odometry.dat)")
    return folder


def _read_shared(folder: Path) -> tuple[dict[int, int], LandmarkMap]:
    """The barcode -> subject map and the surveyed landmark map (covariance diag(x_std^2, y_std^2))."""
    path = folder / "Barcodes.dat"
    table = read_table(path, 2)
    check_integers(path, table, "expected integer subjects and barcodes", 0, "#")
    barcodes = {int(b): int(s) for s, b in table}
    if len(barcodes) != len(table):
        raise FormatError(path, None, "a barcode is listed twice")
    path = folder / "Landmark_Groundtruth.dat"
    lm = read_table(path, 5)
    check_integers(path, lm[:, 0], "expected an integer subject", 0, "#")
    cov = np.zeros((len(lm), 2, 2))
    cov[:, 0, 0], cov[:, 1, 1] = lm[:, 3] ** 2, lm[:, 4] ** 2
    return barcodes, LandmarkMap(lm[:, 0].astype(np.int64), lm[:, 1:3], cov)


def _load_robot(folder: Path, robot: int, barcodes: dict[int, int], landmarks: LandmarkMap) -> Recording:
    repaired = {}
    odo = _read_timed(folder / f"Robot{robot}_Odometry.dat", 3, repaired)
    meas_path = folder / f"Robot{robot}_Measurement.dat"
    meas = _read_timed(meas_path, 4, repaired) if meas_path.is_file() else np.empty((0, 4))
    check_integers(meas_path, meas[:, 1], "expected an integer barcode", 0, "#")

    code = meas[:, 1].astype(np.int64)
    known_codes = np.array(sorted(barcodes), dtype=np.int64)
    known = np.isin(code, known_codes)
    subject = np.full(code.shape, -1, dtype=np.int64)
    subject[known] = [barcodes[c] for c in code[known].tolist()]
    is_robot = known & np.isin(subject, list(ROBOT_SUBJECTS))
    is_landmark = known & ~is_robot
    skipped_codes, skipped_counts = np.unique(code[~known], return_counts=True)

    streams = {
        "velocity": Stream(odo[:, 0], {"v": odo[:, 1], "omega": odo[:, 2]}),
        "landmarks": _observations(meas, subject, is_landmark),
        "robots": _observations(meas, subject, is_robot),
    }
    gt_path = folder / f"Robot{robot}_Groundtruth.dat"
    groundtruth = None
    if gt_path.is_file():
        gt = _read_timed(gt_path, 4, repaired)
        groundtruth = Trajectory.from_planar(gt[:, 0], gt[:, 1:4])
    metadata = {
        "platform": "mrclam",
        "source": "UTIAS MR.CLAM",
        "dataset": folder.name,
        "path": str(folder),
        "robot": robot,
        "clock": "UNIX time [s], shared by the dataset's robots",
        "barcodes": {s: b for b, s in sorted(barcodes.items(), key=lambda kv: kv[1])},
        "skipped_barcodes": dict(zip(skipped_codes.tolist(), skipped_counts.tolist(), strict=True)),
        "units": {"v": "m/s", "omega": "rad/s", "range": "m", "bearing": "rad"},
        "times_repaired": repaired,
    }
    return Recording(f"{folder.name}/robot{robot}", streams, landmarks, None, groundtruth, metadata)


def _read_timed(path: Path, ncols: int, repaired: dict[str, int]) -> np.ndarray:
    """The table of ``path`` sorted by time where a glitch put a stamp out of order (``sort_times``); the
    count of repaired stamps goes to ``repaired`` under the file's name."""
    table, count = sort_times(path, read_table(path, ncols), 0, "#")
    if count:
        repaired[path.name] = count
    return table


def _observations(meas: np.ndarray, subject: np.ndarray, keep: np.ndarray) -> Stream:
    return Stream(meas[keep, 0], {"id": subject[keep], "range": meas[keep, 2], "bearing": meas[keep, 3]})
