"""Corrupted MR.CLAM, Plaza and recording-folder files raise locmap errors, never anything else."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from locmap.data.disk import read_recording, write_recording
from locmap.data.loaders.mrclam import load_mrclam
from locmap.data.loaders.plaza import load_plaza
from locmap.data.recording import LandmarkMap, Recording, Stream
from locmap.data.trajectory import Trajectory
from locmap.errors import LocmapError

HEADER = "# a\n# b\n# c\n# d\n"
MRCLAM = {
    "Barcodes.dat": HEADER + "1 5\n2 14\n6 63\n",
    "Landmark_Groundtruth.dat": HEADER + "6 1.0 2.0 0.1 0.2\n",
    "Robot1_Odometry.dat": HEADER + "0.5 0.1 0.0\n1.5 0.2 0.1\n2.5 0.2 0.1\n",
    "Robot1_Measurement.dat": HEADER + "1.0 14 1.0 0.1\n2.0 63 2.0 0.2\n2.0 34 2.0 0.2\n",
    "Robot1_Groundtruth.dat": HEADER + "0.4 0.0 0.0 0.1\n1.4 0.1 0.0 0.1\n",
}
PLAZA = {
    "P1_DR.txt": "1.0 0.1 0.0\n2.0 0.1 0.01\n3.0 0.2 0.0\n",
    "P1_TD.txt": "1.5 2 5 10.0\n1.6 2 0 11.0\n1.2 2 1 12.0\n",
}
TOKENS = [
    "",
    " ",
    "\n",
    ",",
    "-",
    ".",
    "e",
    "x",
    "nan",
    "inf",
    "1e999",
    "-1",
    "0",
    "7.5",
    "#",
    "\x00",
    "\xff",
]


@st.composite
def corruption(draw, files: dict[str, str]):
    """A copy of ``files`` with one of them edited: characters deleted, replaced, inserted, or truncated."""
    name = draw(st.sampled_from(sorted(files)))
    text = files[name]
    i = draw(st.integers(0, len(text)))
    j = draw(st.integers(i, min(len(text), i + 8)))
    kind = draw(st.sampled_from(["delete", "replace", "insert", "truncate"]))
    new = draw(st.sampled_from(TOKENS)) + draw(st.sampled_from(TOKENS))
    if kind == "delete":
        text = text[:i] + text[j:]
    elif kind == "replace":
        text = text[:i] + new + text[j:]
    elif kind == "insert":
        text = text[:i] + new + text[i:]
    else:
        text = text[:i]
    return {**files, name: text}


def _write(folder: Path, files: dict[str, str]):
    for name, text in files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(text.encode("utf-8", errors="surrogateescape"))


def _only_locmap_errors(load, folder: Path):
    try:
        load(folder)
    except LocmapError:
        pass


FUZZ = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(files=corruption(MRCLAM))
def test_mrclam_fuzz(files):
    with tempfile.TemporaryDirectory() as d:
        _write(Path(d), files)
        _only_locmap_errors(load_mrclam, Path(d))


@FUZZ
@given(files=corruption(PLAZA))
def test_plaza_fuzz(files, tmp_path_factory):
    mat = tmp_path_factory.getbasetemp() / "P1_.mat"
    if not mat.exists():
        import scipy.io

        scipy.io.savemat(
            mat, {"GT": np.array([[1.0, 0, 0, 0], [2.0, 1, 0, 0]]), "TL": np.array([[5.0, 1, 2]])}
        )
    with tempfile.TemporaryDirectory() as d:
        _write(Path(d), files)
        shutil.copy(mat, Path(d) / "P1_.mat")
        _only_locmap_errors(load_plaza, Path(d))


def _recording_files() -> dict[str, str]:
    t = np.array([0.0, 0.5, 1.0])
    rec = Recording(
        "tiny",
        {
            "velocity": Stream(t, {"v": np.ones(3), "omega": np.zeros(3)}),
            "landmarks": Stream(t, {"id": np.array([1, 2, 1]), "range": np.ones(3), "bearing": np.zeros(3)}),
            "detections": Stream(t, {}, {"range": np.arange(4.0)}, np.array([0, 1, 1, 4])),
            "gnss": Stream(t, {"xyz": np.zeros((3, 3)), "cov": np.tile(np.eye(3), (3, 1, 1))}),
        },
        landmarks=LandmarkMap([1, 2], [[0.0, 1.0], [2.0, 3.0]], np.tile(np.eye(2), (2, 1, 1))),
        groundtruth=Trajectory.from_planar(t, np.zeros((3, 3))),
        metadata={"robot": 1},
    )
    with tempfile.TemporaryDirectory() as d:
        out = write_recording(rec, Path(d) / "rec")
        return {str(p.relative_to(out)): p.read_text() for p in sorted(out.rglob("*")) if p.is_file()}


RECORDING = _recording_files()


@FUZZ
@given(files=corruption(RECORDING))
def test_recording_folder_fuzz(files):
    with tempfile.TemporaryDirectory() as d:
        _write(Path(d), files)
        _only_locmap_errors(read_recording, Path(d))
