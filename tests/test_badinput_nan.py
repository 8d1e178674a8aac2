"""A NaN or an infinity in any data file is a FormatError naming the file and the line (text files) or the
variable and index (.mat files): on small copies of each real dataset's files with one value replaced."""

from __future__ import annotations

import gzip
import re
import shutil

import numpy as np
import pytest
import scipy.io

from locmap.data.formats.kitti import read_kitti
from locmap.data.formats.posegraph import read_graph
from locmap.data.formats.tum import read_tum
from locmap.data.loaders.android import load_android
from locmap.data.loaders.carmen import load_carmen
from locmap.data.loaders.mines import load_mines
from locmap.data.loaders.mrclam import load_mrclam_robot
from locmap.data.loaders.plaza import load_plaza
from locmap.data.loaders.victoria_park import load_victoria_park
from locmap.errors import FormatError


def _excerpt(lines: list[str], line: int, column: int, value: str = "nan", sep: str | None = None) -> str:
    """``lines`` joined, with token ``column`` (0-based) of 1-based line ``line`` replaced by ``value``."""
    out = list(lines)
    tokens = out[line - 1].split(sep) if sep else out[line - 1].split()
    float(tokens[column])  # a number was there
    tokens[column] = value
    out[line - 1] = (sep or " ").join(tokens)
    return "\n".join(out) + "\n"


def _head(path, n: int) -> list[str]:
    opener = gzip.open if str(path).endswith(".gz") else open
    with opener(path, "rt", encoding="ascii") as f:
        return [next(f).rstrip("\n") for _ in range(n)]


def _raises_at(name: str, line: int):
    return pytest.raises(FormatError, match=rf"{re.escape(name)}:{line}: ")


MRCLAM_FILES = {
    "Robot1_Odometry.dat": (50, 1),  # forward velocity
    "Robot1_Measurement.dat": (60, 2),  # range
    "Robot1_Groundtruth.dat": (70, 1),  # x
    "Landmark_Groundtruth.dat": (6, 1),  # a landmark's x
}


@pytest.mark.parametrize("name", sorted(MRCLAM_FILES))
def test_mrclam(data, tmp_path, name):
    src = data / "mrclam" / "MRCLAM_Dataset7"
    for f in ("Barcodes.dat", "Landmark_Groundtruth.dat"):
        shutil.copy(src / f, tmp_path / f)
    for f in ("Robot1_Odometry.dat", "Robot1_Measurement.dat", "Robot1_Groundtruth.dat"):
        (tmp_path / f).write_text("\n".join(_head(src / f, 200)) + "\n")
    line, column = MRCLAM_FILES[name]
    lines = (tmp_path / name).read_text().splitlines()
    (tmp_path / name).write_text(_excerpt(lines, line, column))
    with _raises_at(name, line):
        load_mrclam_robot(tmp_path, 1)


def _plaza_copy(data, tmp_path):
    src = data / "plaza"
    for f in ("Plaza1_DR.txt", "Plaza1_TD.txt"):
        (tmp_path / f).write_text("\n".join(_head(src / f, 300)) + "\n")
    m = scipy.io.loadmat(src / "Plaza1_.mat", variable_names=["GT", "TL"])
    return {"GT": m["GT"][:300], "TL": m["TL"]}


@pytest.mark.parametrize("name, line, column", [("Plaza1_DR.txt", 20, 1), ("Plaza1_TD.txt", 30, 3)])
def test_plaza_text(data, tmp_path, name, line, column):
    scipy.io.savemat(tmp_path / "Plaza1_.mat", _plaza_copy(data, tmp_path))
    lines = (tmp_path / name).read_text().splitlines()
    (tmp_path / name).write_text(_excerpt(lines, line, column, "-inf"))
    with _raises_at(name, line):
        load_plaza(tmp_path)


def test_plaza_mat_names_variable_and_index(data, tmp_path):
    m = _plaza_copy(data, tmp_path)
    m["GT"][11, 2] = np.nan
    scipy.io.savemat(tmp_path / "Plaza1_.mat", m)
    with pytest.raises(FormatError, match=r"Plaza1_\.mat: variable GT holds nan at GT\(12, 3\)"):
        load_plaza(tmp_path)


@pytest.mark.parametrize("where", ["speed", "zt"])
def test_victoria_park_mat_names_variable_and_index(data, tmp_path, where):
    src = data / "victoria_park"
    shutil.copy(src / "info.txt", tmp_path / "info.txt")
    dr = scipy.io.loadmat(src / "aa3_dr.mat")
    dr = {k: dr[k][:500] for k in ("time", "speed", "steering")}
    det = scipy.io.loadmat(src / "VictoriaParkSinSincronizar.mat", variable_names=["TLsr", "zt"])
    det = {"TLsr": det["TLsr"][:, :50], "zt": det["zt"][:, :50]}
    if where == "speed":
        dr["speed"][16, 0] = np.inf
        expected = r"variable speed holds inf at speed\(17, 1\)"
    else:
        k = next(i for i, z in enumerate(det["zt"][0]) if np.size(z) >= 6)
        det["zt"][0, k] = np.array(det["zt"][0, k], dtype=float)
        det["zt"][0, k][0, 1] = np.nan
        expected = rf"variable zt\{{{k + 1}\}} holds nan at zt\{{{k + 1}\}}\(1, 2\)"
    scipy.io.savemat(tmp_path / "aa3_dr.mat", dr)
    scipy.io.savemat(tmp_path / "VictoriaParkSinSincronizar.mat", det)
    with pytest.raises(FormatError, match=expected):
        load_victoria_park(tmp_path)


@pytest.mark.parametrize("tag, column", [("FLASER", 2), ("ODOM", 1)])
def test_carmen(data, tmp_path, tag, column):
    lines = _head(data / "carmen" / "intel-corrected.log.gz", 300)
    line = next(n for n, s in enumerate(lines, start=1) if s.startswith(tag + " ") and n > 20)
    path = tmp_path / "intel.log"
    path.write_text(_excerpt(lines, line, column))
    with _raises_at("intel.log", line):
        load_carmen(path)


def test_mines(data, tmp_path):
    path = tmp_path / "exp1.dat"
    path.write_text(_excerpt(_head(data / "mines" / "exp1.dat", 5), 3, 100))
    with _raises_at("exp1.dat", 3):
        load_mines(path)


@pytest.mark.parametrize("suffix, line, column", [("_derived.csv", 5, 15), ("_ground_truth.csv", 4, 3)])
def test_android(data, tmp_path, suffix, line, column):
    src = data / "gnss" / "android"
    for f in src.glob("*.csv"):
        shutil.copy(f, tmp_path / f.name)
    path = next(tmp_path.glob(f"*{suffix}"))
    path.write_text(_excerpt(path.read_text().splitlines(), line, column, "NaN", sep=","))
    with _raises_at(path.name, line):
        load_android(tmp_path)


def test_tum_and_kitti(data, tmp_path):
    src = data / "trajectories"
    tum = tmp_path / "fr1.txt"
    tum.write_text(_excerpt(_head(src / "freiburg1_xyz-groundtruth.txt", 40), 30, 2))
    with _raises_at("fr1.txt", 30):
        read_tum(tum)
    kitti = tmp_path / "kitti.txt"
    kitti.write_text(_excerpt(_head(src / "KITTI_00_gt.txt", 20), 7, 3, "inf"))
    with _raises_at("kitti.txt", 7):
        read_kitti(kitti)


@pytest.mark.parametrize(
    "name, line, column",
    [("intel.g2o", 1729, 3), ("gtsam_w100.graph", 5, 2), ("gtsam_pose2example.txt", 4, 2)],
)
def test_pose_graphs(data, tmp_path, name, line, column):
    lines = (data / "posegraph" / name).read_text().splitlines()
    path = tmp_path / name
    path.write_text(_excerpt(lines, line, column))
    with _raises_at(name, line):
        read_graph(path)
