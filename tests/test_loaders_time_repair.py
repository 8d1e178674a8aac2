"""Time stamps out of order: a glitch of at most 1 s is sorted away, counted and reported; more is refused."""

from __future__ import annotations

import json
import shutil
import warnings

import numpy as np
import pytest

from locmap.cli import main
from locmap.data.disk import TimeOrderWarning, read_recording, sort_times, write_recording
from locmap.data.loaders.mrclam import load_mrclam_robot
from locmap.errors import FormatError

END = 1248446196.0  # the excerpt: Dataset7 robot 1 up to this time, about 7 s of odometry


@pytest.fixture
def glitch(data, tmp_path):
    """A Dataset7 excerpt of robot 1 whose first odometry stamp lies 0.1 s after the second (the issue's
    case), written from the shared data into a temporary folder."""
    source, folder = data / "mrclam" / "MRCLAM_Dataset7", tmp_path / "MRCLAM_Dataset7"
    folder.mkdir()
    for name in ("Barcodes.dat", "Landmark_Groundtruth.dat"):
        shutil.copy(source / name, folder / name)
    for name in ("Robot1_Odometry.dat", "Robot1_Groundtruth.dat", "Robot1_Measurement.dat"):
        lines = (source / name).read_text().splitlines(keepends=True)
        header = [line for line in lines if line.startswith("#")]
        rows = [line for line in lines if not line.startswith("#") and float(line.split()[0]) < END]
        if name == "Robot1_Odometry.dat":
            _, rest = rows[0].split(None, 1)
            rows[0] = f"{float(rows[1].split()[0]) + 0.1:.3f} \t {rest}"
        (folder / name).write_text("".join(header + rows))
    return folder


def test_first_stamp_later_than_the_second_is_sorted_and_counted(glitch):
    raw = np.loadtxt(glitch / "Robot1_Odometry.dat")
    assert raw[0, 0] - raw[1, 0] == pytest.approx(0.1, abs=1e-6)  # the case, at the file's start
    with pytest.warns(TimeOrderWarning, match=r"Robot1_Odometry\.dat:6: 1 time stamp\(s\) out of order"):
        rec = load_mrclam_robot(glitch, 1)
    assert rec.metadata["times_repaired"] == {"Robot1_Odometry.dat": 1}
    v = rec["velocity"]
    assert np.all(np.diff(v.t) >= 0)
    # the first row goes where its time belongs; every other row keeps its order
    order = np.argsort(raw[:, 0], kind="stable")
    assert order[0] == 1 and sorted(order.tolist()) == list(range(len(raw)))
    np.testing.assert_array_equal(v.t, raw[order, 0])
    np.testing.assert_array_equal(v["v"], raw[order, 1])
    np.testing.assert_array_equal(v["omega"], raw[order, 2])
    assert rec.platform == "mrclam"


def test_sort_times_counts_the_fewest_stamps_that_moved_sort_the_file(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("h\n1\n3\n2.5\n2.8\n4\n")
    table = np.array([[1.0, 0.0], [3.0, 1.0], [2.5, 2.0], [2.8, 3.0], [4.0, 4.0]])
    with pytest.warns(TimeOrderWarning, match=r"t\.txt:4: 1 time stamp"):  # 3 moved behind 2.8
        out, count = sort_times(path, table, 1)
    assert count == 1
    np.testing.assert_array_equal(out, table[[0, 2, 3, 1, 4]])
    t = np.array([[1.0], [3.0], [2.0], [4.0], [3.5], [3.5]])  # 3 and 4 out of place; equal stamps stay put
    with pytest.warns(TimeOrderWarning, match="2 time stamp"):
        assert sort_times(path, t, 1)[1] == 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # ordered: no warning, the same table
        same, none = sort_times(path, np.sort(table, axis=0), 1)
    assert none == 0


def test_a_jump_back_beyond_the_limit_or_a_nan_is_refused(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("h\n10\n11\n9.9\n")
    with pytest.raises(FormatError, match=r"t\.txt:4: time jumps back by more than 1 s"):
        sort_times(path, np.array([[10.0], [11.0], [9.9]]), 1)
    with pytest.warns(TimeOrderWarning, match="by up to 1.1 s"):
        out, count = sort_times(path, np.array([[10.0], [11.0], [9.9]]), 1, max_back=2.0)
    assert count == 1
    with pytest.raises(FormatError, match=r"t\.txt:3: times must be finite"):
        sort_times(path, np.array([[10.0], [np.nan], [12.0]]), 1)


def test_recording_folder_keeps_the_platform(glitch, tmp_path):
    with pytest.warns(TimeOrderWarning):
        rec = load_mrclam_robot(glitch, 1)
    folder = write_recording(rec, tmp_path / "rec")
    index = json.loads((folder / "recording.json").read_text())
    assert index["platform"] == "mrclam" and "platform" not in index["metadata"]
    assert read_recording(folder).platform == "mrclam"
    index["platform"] = 7
    (folder / "recording.json").write_text(json.dumps(index))
    with pytest.raises(FormatError, match="platform must be a string or null"):
        read_recording(folder)


def test_cli_prints_the_repair(glitch, tmp_path, capsys):
    code = main(
        ["run", "dead-reckoning", "--dataset", str(glitch), "--out", str(tmp_path / "r"), "--no-report"]
    )
    assert code == 0
    err = capsys.readouterr().err
    assert "Robot1_Odometry.dat: 1 time stamp(s) out of order, sorted by time" in err
