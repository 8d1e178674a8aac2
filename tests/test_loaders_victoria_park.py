"""Victoria Park loader against the raw .mat files read independently with scipy.io.loadmat."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import scipy.io

from locmap.data.loaders.victoria_park import load_victoria_park
from locmap.errors import FormatError, SettingsError


@pytest.fixture(scope="module")
def vp(data):
    folder = data / "victoria_park"
    return folder, load_victoria_park(folder)


def test_stream_lengths_and_values(vp):
    folder, rec = vp
    dr = scipy.io.loadmat(folder / "aa3_dr.mat")
    gps = scipy.io.loadmat(folder / "aa3_gpsx.mat")
    s = rec["speed_steering"]
    assert len(s) == 61945 == dr["time"].size
    np.testing.assert_array_equal(s.t, dr["time"].ravel() / 1000.0)
    np.testing.assert_array_equal(s["speed"], dr["speed"].ravel())
    np.testing.assert_array_equal(s["steering"], dr["steering"].ravel())
    g = rec["gnss"]
    assert len(g) == 4466 == gps["timeGps"].size
    np.testing.assert_array_equal(g.t, gps["timeGps"].ravel() / 1000.0)
    np.testing.assert_array_equal(g["xyz"][:, 0], gps["Lo_m"].ravel())
    np.testing.assert_array_equal(g["xyz"][:, 1], gps["La_m"].ravel())
    assert np.all(g["xyz"][:, 2] == 0)


def test_detections_ragged(vp):
    folder, rec = vp
    raw = scipy.io.loadmat(folder / "VictoriaParkSinSincronizar.mat")
    zt = raw["zt"].ravel()
    d = rec["detections"]
    assert len(d) == 7249 == raw["TLsr"].size
    np.testing.assert_array_equal(d.t, raw["TLsr"].ravel())
    counts = np.array([z.shape[1] if z.size else 0 for z in zt])
    np.testing.assert_array_equal(np.diff(d.offsets), counts)
    assert d.offsets[-1] == 52974
    for i in (0, 1000, len(zt) - 1):
        row = d.row(i)
        np.testing.assert_array_equal(row["range"], zt[i][0])
        np.testing.assert_allclose(row["bearing"], zt[i][1] - np.pi / 2, atol=1e-15)
        np.testing.assert_array_equal(row["diameter"], zt[i][2])
    assert np.all(np.abs(d["bearing"]) <= np.pi / 2)
    assert np.sum(counts == 0) == 19


def test_one_clock_in_seconds(vp):
    folder, rec = vp
    # the unsynchronized file repeats the dead-reckoning clock in seconds: it must equal ours
    raw = scipy.io.loadmat(folder / "VictoriaParkSinSincronizar.mat", variable_names=["time"])
    np.testing.assert_allclose(rec["speed_steering"].t, raw["time"].ravel(), rtol=0, atol=1e-9)
    for name in rec.streams:
        t = rec[name].t
        assert np.all(np.diff(t) >= 0)
        assert 15.0 < t[0] < 25.0 and 1560.0 < t[-1] < 1575.0
    starts = [rec[n].t[0] for n in rec.streams]
    assert max(starts) - min(starts) < 1.5


def test_car_constants_from_info_txt(vp):
    _, rec = vp
    assert rec.metadata["car"] == {"a": 0.95, "b": 0.5, "H": 0.76, "L": 2.83}


def test_missing_and_corrupt_files(tmp_path, data):
    with pytest.raises(SettingsError, match="not a Victoria Park folder"):
        load_victoria_park(tmp_path)
    src = data / "victoria_park"
    for name in ("aa3_dr.mat", "VictoriaParkSinSincronizar.mat", "info.txt"):
        shutil.copy(src / name, tmp_path / name)
    rec = load_victoria_park(tmp_path)
    assert "gnss" not in rec and len(rec["detections"]) == 7249
    (tmp_path / "aa3_dr.mat").write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(FormatError, match="aa3_dr.mat: not a readable MATLAB file"):
        load_victoria_park(tmp_path)
    scipy.io.savemat(tmp_path / "aa3_dr.mat", {"time": np.arange(3.0), "speed": np.zeros(3)})
    with pytest.raises(FormatError, match="missing variable.*steering"):
        load_victoria_park(tmp_path)
    scipy.io.savemat(
        tmp_path / "aa3_dr.mat", {"time": np.array([2.0, 1.0]), "speed": np.zeros(2), "steering": np.zeros(2)}
    )
    with pytest.raises(FormatError, match="non-decreasing"):
        load_victoria_park(tmp_path)
