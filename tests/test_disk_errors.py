"""Malformed recording folders raise FormatError naming the file and the line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from locmap.data.disk import read_recording, read_table, write_recording
from locmap.data.recording import LandmarkMap, Recording, Stream
from locmap.data.trajectory import Trajectory
from locmap.errors import FormatError, SettingsError


@pytest.fixture
def folder(tmp_path):
    t = np.array([0.0, 0.5, 1.0])
    rec = Recording(
        "tiny",
        {
            "velocity": Stream(t, {"v": np.ones(3), "omega": np.zeros(3)}),
            "detections": Stream(t, {}, {"range": np.arange(4.0)}, np.array([0, 1, 1, 4])),
        },
        landmarks=LandmarkMap([1, 2], [[0.0, 1.0], [2.0, 3.0]]),
        groundtruth=Trajectory.from_planar(t, np.zeros((3, 3))),
    )
    return write_recording(rec, tmp_path / "rec")


def _edit(path, old, new):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_bad_number_names_its_line(folder):
    _edit(folder / "streams" / "velocity.csv", "\n0.5,", "\n0.5x,")
    with pytest.raises(FormatError, match=r"velocity\.csv:3: expected a number, got '0\.5x'"):
        read_recording(folder)


def test_missing_column_names_its_line(folder):
    path = folder / "streams" / "velocity.csv"
    lines = path.read_text().splitlines()
    lines[3] = lines[3].rsplit(",", 1)[0]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=r"velocity\.csv:4: expected 3 numbers, got 2"):
        read_recording(folder)


def test_wrong_header(folder):
    _edit(folder / "streams" / "velocity.csv", "t,v,omega", "t,v,w")
    with pytest.raises(FormatError, match=r"velocity\.csv:1: expected columns \['v', 'omega'\]"):
        read_recording(folder)
    _edit(folder / "streams" / "velocity.csv", "t,v,w", "time,v,omega")
    with pytest.raises(FormatError, match=r"velocity\.csv:1: the first column must be t"):
        read_recording(folder)


def test_times_going_back(folder):
    _edit(folder / "streams" / "velocity.csv", "\n1.0,", "\n0.25,")
    with pytest.raises(FormatError, match=r"velocity\.csv:4: times must be non-decreasing"):
        read_recording(folder)


def test_ragged_event_column(folder):
    path = folder / "streams" / "detections_ragged.csv"
    assert path.read_text().splitlines()[1:] == ["0,0.0", "2,1.0", "2,2.0", "2,3.0"]
    path.write_text("event,range\n0,0.0\n2,1.0\n3,2.0\n")
    with pytest.raises(FormatError, match=r"detections_ragged\.csv:4: event must be an integer in \[0, 3\)"):
        read_recording(folder)
    path.write_text("event,range\n2,0.0\n0,1.0\n")
    with pytest.raises(FormatError, match=r"detections_ragged\.csv:3: event must be non-decreasing"):
        read_recording(folder)


def test_index_errors(folder):
    index = folder / "recording.json"
    good = index.read_text()
    index.write_text(good.replace('"streams": {', '"streams": {,', 1))
    with pytest.raises(FormatError, match=r"recording\.json:\d+: not valid JSON"):
        read_recording(folder)
    spec = json.loads(good)
    spec["version"] = 99
    index.write_text(json.dumps(spec))
    with pytest.raises(FormatError, match="version 99 is not supported"):
        read_recording(folder)
    spec = json.loads(good)
    spec["streams"]["velocity"]["events"] = 4
    index.write_text(json.dumps(spec))
    with pytest.raises(FormatError, match=r"velocity\.csv: expected 4 events"):
        read_recording(folder)
    spec = json.loads(good)
    del spec["name"]
    index.write_text(json.dumps(spec))
    with pytest.raises(FormatError, match="missing key 'name'"):
        read_recording(folder)
    index.write_text(good)
    (folder / "streams" / "velocity.csv").unlink()
    with pytest.raises(FormatError, match=r"recording\.json: stream 'velocity': file streams/velocity\.csv"):
        read_recording(folder)


def test_map_and_groundtruth_errors(folder):
    _edit(folder / "landmarks.csv", "id,x,y", "id,x,q")
    with pytest.raises(FormatError, match=r"landmarks\.csv:1: expected columns"):
        read_recording(folder)
    _edit(folder / "landmarks.csv", "id,x,q", "id,x,y")
    _edit(folder / "landmarks.csv", "\n2,", "\n2.5,")
    with pytest.raises(FormatError, match=r"landmarks\.csv:3: field 'id' must hold int64"):
        read_recording(folder)
    _edit(folder / "landmarks.csv", "\n2.5,", "\n2,")
    path = folder / "groundtruth.csv"
    lines = path.read_text().splitlines()
    lines[2] = ",".join(lines[2].split(",")[:4] + ["0.5", "0.0", "0.0", "0.0"])
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=r"groundtruth\.csv:3: expected finite values, unit quaternion"):
        read_recording(folder)


def test_not_a_recording_folder(tmp_path):
    with pytest.raises(SettingsError, match="not a recording folder"):
        read_recording(tmp_path)


def test_read_table(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("# header\n1 2 3\n\n4 5 6\n")
    np.testing.assert_array_equal(read_table(path, 3), [[1, 2, 3], [4, 5, 6]])
    assert read_table(path, 3, skip_rows=2).shape == (1, 3)
    with pytest.raises(FormatError, match=r"t\.txt:2: expected 2 numbers, got 3"):
        read_table(path, 2)
    path.write_bytes(b"1 2\n\xff\xfe 3\n")
    with pytest.raises(FormatError, match=r"t\.txt:2: expected a number"):
        read_table(path, 2)
    path.write_text("")
    assert read_table(path, 4).shape == (0, 4)
    with pytest.raises(SettingsError, match="file not found"):
        read_table(tmp_path / "nope.txt", 2)
