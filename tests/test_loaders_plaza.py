"""Plaza loader against the raw files, and run selection in a folder holding several runs."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from locmap.data.loaders.plaza import load_plaza, plaza_runs
from locmap.errors import FormatError, SettingsError


@pytest.fixture(scope="module")
def plaza(data):
    return data / "plaza"


def test_streams_match_raw_files(plaza):
    rec = load_plaza(plaza)
    dr = np.loadtxt(plaza / "Plaza1_DR.txt")
    td = np.loadtxt(plaza / "Plaza1_TD.txt")
    mat = scipy.io.loadmat(plaza / "Plaza1_.mat")
    inc = rec["increments"]
    assert len(inc) == len(dr) == 9657
    np.testing.assert_array_equal(inc.t, dr[:, 0])
    np.testing.assert_array_equal(inc["distance"], dr[:, 1])
    np.testing.assert_array_equal(inc["dtheta"], dr[:, 2])
    b = rec["beacons"]
    assert len(b) == len(td) == 3529
    order = np.argsort(td[:, 0], kind="stable")
    np.testing.assert_array_equal(b.t, td[order, 0])
    np.testing.assert_array_equal(b["id"], td[order, 2].astype(int))
    np.testing.assert_array_equal(b["range"], td[order, 3])
    assert set(b["id"].tolist()) == {0, 1, 5, 6}
    assert rec.metadata["ranges_reordered"] == int(np.sum(np.diff(td[:, 0]) < 0)) == 2
    np.testing.assert_array_equal(rec.groundtruth.t, mat["GT"][:, 0])
    np.testing.assert_allclose(rec.groundtruth.planar[:, :2], mat["GT"][:, 1:3], atol=1e-12)
    np.testing.assert_array_equal(rec.beacons.ids, mat["TL"][:, 0].astype(int))
    np.testing.assert_array_equal(rec.beacons.xy, mat["TL"][:, 1:3])
    # every beacon heard is on the map
    assert np.all(rec.beacons.index(b["id"]) >= 0)


def _two_runs(tmp_path, plaza):
    for run in ("Plaza1", "Plaza2"):
        for suffix in ("_DR.txt", "_TD.txt", "_.mat"):
            (tmp_path / f"{run}{suffix}").symlink_to(plaza / f"Plaza1{suffix}")
    return tmp_path


def test_run_selection(tmp_path, plaza):
    folder = _two_runs(tmp_path, plaza)
    assert plaza_runs(folder) == ["Plaza1", "Plaza2"]
    with pytest.raises(SettingsError, match="several runs: choose one of Plaza1, Plaza2"):
        load_plaza(folder)
    rec = load_plaza(folder, run="Plaza2")
    assert rec.name == "Plaza2" and rec.metadata["run"] == "Plaza2"
    assert len(rec["increments"]) == 9657
    with pytest.raises(SettingsError, match="no run 'Plaza3'; runs there: Plaza1, Plaza2"):
        load_plaza(folder, run="Plaza3")
    assert load_plaza(plaza, run="Plaza1").name == "Plaza1"


def test_missing_and_malformed_files(tmp_path, plaza):
    with pytest.raises(SettingsError, match="not a Plaza folder"):
        load_plaza(tmp_path)
    (tmp_path / "P_DR.txt").write_text("1.0 0.1 0.0\n2.0 0.1\n")
    with pytest.raises(SettingsError, match="lacks its file P_TD.txt"):
        load_plaza(tmp_path)
    (tmp_path / "P_TD.txt").write_text("1.5 2 5 10.0\n")
    (tmp_path / "P_.mat").symlink_to(plaza / "Plaza1_.mat")
    with pytest.raises(FormatError, match=r"P_DR\.txt:2: expected 3 numbers"):
        load_plaza(tmp_path)
    (tmp_path / "P_DR.txt").write_text("1.0 0.1 0.0\n2.0 0.1 0.0\n")
    (tmp_path / "P_TD.txt").write_text("1.5 2 5 10.0\n1.6 2 5.5 11.0\n")
    with pytest.raises(FormatError, match=r"P_TD\.txt:2: expected integer ids"):
        load_plaza(tmp_path)
    (tmp_path / "P_TD.txt").write_text("1.5 2 5 10.0\n")
    assert len(load_plaza(tmp_path)["beacons"]) == 1
    (tmp_path / "P_.mat").unlink()
    scipy.io.savemat(tmp_path / "P_.mat", {"GT": np.zeros((3, 3)), "TL": np.zeros((1, 3))})
    with pytest.raises(FormatError, match=r"P_\.mat: variable GT must be a numeric N x 4 matrix"):
        load_plaza(tmp_path)
