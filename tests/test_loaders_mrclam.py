"""MR.CLAM loader against the raw files read independently with numpy.loadtxt."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.loaders.mrclam import load_mrclam, load_mrclam_robot, mrclam_robots
from locmap.errors import FormatError, SettingsError

HEADER = "# a\n# b\n# c\n# d\n"


@pytest.fixture(scope="module")
def d7(data):
    folder = data / "mrclam" / "MRCLAM_Dataset7"
    return folder, load_mrclam(folder)


def test_every_robot_loads_on_one_clock(d7):
    folder, recs = d7
    assert [r.metadata["robot"] for r in recs] == [1, 2, 3, 4, 5]
    spans = np.array([r.span for r in recs])
    # one UNIX clock: the robots' runs overlap for all but a few seconds of ~900 s
    assert spans[:, 0].max() - spans[:, 0].min() < 20.0
    assert 880.0 < spans[:, 1].min() - spans[:, 0].max() < 900.0
    assert spans[0, 0] > 1.2e9


@pytest.mark.parametrize("robot", [1, 3, 5])
def test_streams_match_raw_files(d7, robot):
    folder, recs = d7
    rec = recs[robot - 1]
    odo = np.loadtxt(folder / f"Robot{robot}_Odometry.dat")
    v = rec["velocity"]
    assert len(v) == len(odo)
    np.testing.assert_array_equal(v.t, odo[:, 0])
    np.testing.assert_array_equal(v["v"], odo[:, 1])
    np.testing.assert_array_equal(v["omega"], odo[:, 2])

    meas = np.loadtxt(folder / f"Robot{robot}_Measurement.dat")
    codes = np.loadtxt(folder / "Barcodes.dat").astype(int)
    to_subject = {b: s for s, b in codes}
    subject = np.array([to_subject.get(int(b), -1) for b in meas[:, 1]])
    lm = (subject >= 6) & (subject <= 20)
    rb = (subject >= 1) & (subject <= 5)
    for name, keep in (("landmarks", lm), ("robots", rb)):
        s = rec[name]
        assert len(s) == keep.sum()
        np.testing.assert_array_equal(s.t, meas[keep, 0])
        np.testing.assert_array_equal(s["id"], subject[keep])
        np.testing.assert_array_equal(s["range"], meas[keep, 2])
        np.testing.assert_array_equal(s["bearing"], meas[keep, 3])
    skipped = rec.metadata["skipped_barcodes"]
    assert sum(skipped.values()) == len(meas) - lm.sum() - rb.sum()

    gt = np.loadtxt(folder / f"Robot{robot}_Groundtruth.dat")
    assert len(rec.groundtruth) == len(gt)
    np.testing.assert_allclose(rec.groundtruth.planar[[0, -1]], gt[[0, -1], 1:4], atol=1e-12)
    np.testing.assert_array_equal(rec.groundtruth.t, gt[:, 0])


def test_robot_barcodes_go_to_robots_stream(d7):
    _, recs = d7
    for rec in recs:
        ids = rec["robots"]["id"]
        assert set(np.unique(ids)) <= {1, 2, 3, 4, 5} - {rec.metadata["robot"]}
        assert set(np.unique(rec["landmarks"]["id"])) <= set(range(6, 21))
        assert rec["landmarks"]["id"].dtype == np.int64


def test_unknown_barcodes_34_and_52_are_counted(d7):
    folder, recs = d7
    total = {}
    for rec in recs:
        for code, n in rec.metadata["skipped_barcodes"].items():
            total[code] = total.get(code, 0) + n
    raw = np.concatenate([np.loadtxt(folder / f"Robot{k}_Measurement.dat")[:, 1] for k in range(1, 6)])
    assert set(total) == {34, 52}
    assert total == {34: int(np.sum(raw == 34)), 52: int(np.sum(raw == 52))}


def test_landmark_map_from_groundtruth_file(d7):
    folder, recs = d7
    raw = np.loadtxt(folder / "Landmark_Groundtruth.dat")
    m = recs[0].landmarks
    np.testing.assert_array_equal(m.ids, raw[:, 0].astype(int))
    np.testing.assert_array_equal(m.xy, raw[:, 1:3])
    np.testing.assert_array_equal(m.cov[:, 0, 0], raw[:, 3] ** 2)
    np.testing.assert_array_equal(m.cov[:, 1, 1], raw[:, 4] ** 2)
    assert np.all(m.cov[:, 0, 1] == 0)


def test_dataset1_has_landmarks_but_no_groundtruth(data):
    folder = data / "mrclam" / "MRCLAM_Dataset1"
    rec = load_mrclam_robot(folder, 2)
    assert rec.groundtruth is None
    assert len(rec.landmarks) == 15
    raw = np.loadtxt(folder / "Robot2_Measurement.dat")
    assert len(rec["landmarks"]) + len(rec["robots"]) + sum(rec.metadata["skipped_barcodes"].values()) == len(
        raw
    )
    assert mrclam_robots(folder) == [1, 2, 3, 4, 5]


def test_unknown_robot_is_a_settings_error(data):
    with pytest.raises(SettingsError, match="robots there: 1, 2, 3, 4, 5"):
        load_mrclam_robot(data / "mrclam" / "MRCLAM_Dataset7", 6)


def _tiny(folder, measurement="1.0 5 1.0 0.1\n2.0 63 2.0 0.2\n", barcodes="1 5\n6 63\n"):
    folder.mkdir()
    (folder / "Barcodes.dat").write_text(HEADER + barcodes)
    (folder / "Landmark_Groundtruth.dat").write_text(HEADER + "6 1.0 2.0 0.1 0.2\n")
    (folder / "Robot1_Odometry.dat").write_text(HEADER + "0.5 0.1 0.0\n1.5 0.2 0.1\n")
    (folder / "Robot1_Measurement.dat").write_text(HEADER + measurement)
    return folder


def test_tiny_folder_without_data(tmp_path):
    rec = load_mrclam(_tiny(tmp_path / "MRCLAM_DatasetX"))[0]
    assert rec["robots"]["id"].tolist() == [1]
    assert rec["landmarks"]["id"].tolist() == [6]
    assert rec.groundtruth is None


def test_malformed_line_names_file_and_line(tmp_path):
    folder = _tiny(tmp_path / "bad", measurement="1.0 5 1.0 0.1\n2.0 63 oops 0.2\n")
    with pytest.raises(FormatError, match=r"Robot1_Measurement\.dat:6: expected a number"):
        load_mrclam(folder)
    folder = _tiny(tmp_path / "short", measurement="1.0 5 1.0 0.1\n2.0 63 2.0\n")
    with pytest.raises(FormatError, match=r"Robot1_Measurement\.dat:6: expected 4 numbers"):
        load_mrclam(folder)
    folder = _tiny(tmp_path / "order", measurement="3.5 5 1.0 0.1\n2.0 63 2.0 0.2\n")
    with pytest.raises(FormatError, match=r"Robot1_Measurement\.dat:6: time jumps back by more than 1 s"):
        load_mrclam(folder)
    folder = _tiny(tmp_path / "code", measurement="1.0 5.5 1.0 0.1\n")
    with pytest.raises(FormatError, match=r"Robot1_Measurement\.dat:5: expected an integer"):
        load_mrclam(folder)


def test_not_an_mrclam_folder(tmp_path):
    with pytest.raises(SettingsError, match="not an MR.CLAM dataset folder"):
        load_mrclam(tmp_path)
    with pytest.raises(SettingsError, match="not found"):
        load_mrclam(tmp_path / "missing")
