"""write_recording / read_recording give back exactly what was written, for every loader's output."""

from __future__ import annotations

import json

import numpy as np
import pytest

from locmap.data import disk
from locmap.data.datasets import load_recording
from locmap.data.disk import jsonable, read_recording, read_recordings, write_recording, write_recordings
from locmap.data.loaders.mrclam import load_mrclam_robot
from locmap.data.loaders.plaza import load_plaza
from locmap.data.loaders.victoria_park import load_victoria_park
from locmap.data.recording import LandmarkMap, Recording, Stream
from locmap.data.trajectory import Trajectory
from locmap.errors import InputError, SettingsError


def assert_same(a: Recording, b: Recording):
    assert a.name == b.name
    assert list(a.streams) == list(b.streams)
    for name, s in a.streams.items():
        r = b[name]
        np.testing.assert_array_equal(s.t, r.t)
        for group in ("fields", "ragged"):
            x, y = getattr(s, group), getattr(r, group)
            assert list(x) == list(y), (name, group)
            for k in x:
                assert x[k].dtype == y[k].dtype and x[k].shape == y[k].shape, (name, k)
                np.testing.assert_array_equal(x[k], y[k])
        if s.offsets is None:
            assert r.offsets is None
        else:
            np.testing.assert_array_equal(s.offsets, r.offsets)
    for key in ("landmarks", "beacons"):
        m, n = getattr(a, key), getattr(b, key)
        assert (m is None) == (n is None)
        if m is not None:
            np.testing.assert_array_equal(m.ids, n.ids)
            np.testing.assert_array_equal(m.xy, n.xy)
            assert (m.cov is None) == (n.cov is None)
            if m.cov is not None:
                np.testing.assert_array_equal(m.cov, n.cov)
    assert (a.groundtruth is None) == (b.groundtruth is None)
    if a.groundtruth is not None:
        np.testing.assert_array_equal(a.groundtruth.t, b.groundtruth.t)
        np.testing.assert_array_equal(a.groundtruth.xyz, b.groundtruth.xyz)
        np.testing.assert_allclose(a.groundtruth.quat, b.groundtruth.quat, rtol=0, atol=1e-15)
    assert jsonable(dict(a.metadata)) == b.metadata


def _excerpt(rec: Recording, seconds: float) -> Recording:
    t0 = rec.span[0]
    return rec.between(t0 + 10.0, t0 + 10.0 + seconds)


def _loaded(data, which):
    if which == "mrclam7":
        return load_mrclam_robot(data / "mrclam" / "MRCLAM_Dataset7", 3)
    if which == "mrclam1":
        return load_mrclam_robot(data / "mrclam" / "MRCLAM_Dataset1", 1)
    if which == "victoria-park":
        return load_victoria_park(data / "victoria_park")
    if which == "plaza1":
        return load_plaza(data / "plaza")
    return load_recording(which, data_dir=data)


@pytest.mark.parametrize("which", ["mrclam7", "mrclam1", "victoria-park", "plaza1", "aces-log", "mines1"])
def test_loaded_datasets_round_trip(data, tmp_path, which):
    rec = _excerpt(_loaded(data, which), 60.0)
    assert all(len(s) > 0 for s in rec.streams.values())
    out = write_recording(rec, tmp_path / "rec")
    assert_same(rec, read_recording(out))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec"]


def _synthetic() -> Recording:
    rng = np.random.default_rng(3)
    n = 7
    t = np.sort(rng.uniform(0, 10, n))
    cov = np.einsum("nij,nkj->nik", *(rng.normal(size=(2, n, 3, 3))))
    gnss = Stream(t, {"xyz": rng.normal(size=(n, 3)), "cov": cov, "valid": rng.random(n) > 0.5})
    offsets = np.array([0, 2, 2, 5, 5, 5, 6, 9])
    scans = Stream(
        t,
        {"angle_min": np.full(n, -np.pi), "n": np.arange(n)},
        {"ranges": rng.uniform(0, 5, 9), "hit": np.arange(9) % 2 == 0},
        offsets,
    )
    empty = Stream(np.empty(0), {"id": np.empty(0, dtype=np.int64), "range": np.empty(0)})
    lm = LandmarkMap([3, 1], rng.normal(size=(2, 3)), np.stack([np.eye(3), 2 * np.eye(3)]))
    beacons = LandmarkMap([7], [[1.0, 2.0]])
    gt = Trajectory.from_planar(t, rng.normal(size=(n, 3)))
    meta = {"robot": 2, "wheel_radius": np.float64(0.035), "nested": {5: [1, 2]}, "arr": np.arange(3)}
    return Recording("synthetic", {"gnss": gnss, "scans": scans, "beacons": empty}, lm, beacons, gt, meta)


def test_synthetic_round_trip_with_matrices_bools_and_empty_events(tmp_path):
    rec = _synthetic()
    out = write_recording(rec, tmp_path / "syn")
    back = read_recording(out)
    assert_same(rec, back)
    header = (out / "streams" / "gnss.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "xyz_0", "xyz_1", "xyz_2"] and header[4:6] == ["cov_0_0", "cov_0_1"]
    ragged = np.loadtxt(out / "streams" / "scans_ragged.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(ragged[:, 0], [0, 0, 2, 2, 2, 5, 6, 6, 6])
    assert (out / "landmarks.csv").read_text().splitlines()[0] == (
        "id,x,y,z,var_x,cov_xy,cov_xz,var_y,cov_yz,var_z"
    )
    assert (out / "groundtruth.csv").read_text().splitlines()[0] == "t,x,y,z,qw,qx,qy,qz"
    assert back.metadata["nested"] == {"5": [1, 2]}


def test_overwrite_only_when_asked_and_atomic(tmp_path, monkeypatch):
    rec = _synthetic()
    out = write_recording(rec, tmp_path / "syn")
    with pytest.raises(SettingsError, match="exists and is not empty"):
        write_recording(rec, out)
    smaller = rec.between(0.0, 5.0)
    write_recording(smaller, out, overwrite=True)
    assert len(read_recording(out)["gnss"]) == len(smaller["gnss"])

    def boom(*args):
        raise RuntimeError("disk full")

    monkeypatch.setattr(disk, "_write_map", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        write_recording(rec, out, overwrite=True)
    assert len(read_recording(out)["gnss"]) == len(smaller["gnss"])  # the good folder is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["syn"]  # and no temporary folder is left
    (tmp_path / "empty").mkdir()
    monkeypatch.undo()
    write_recording(rec, tmp_path / "empty")  # an empty folder may be filled


def test_unwritable_recordings_are_input_errors(tmp_path):
    bad = Recording("x", {"s": Stream([0.0], {"label": np.array(["a"])})})
    with pytest.raises(InputError, match="not numeric"):
        write_recording(bad, tmp_path / "x")
    bad = Recording("x", {"a b": Stream([0.0])})
    with pytest.raises(InputError, match="stream name"):
        write_recording(bad, tmp_path / "x")
    assert not any(tmp_path.iterdir())


def test_several_robots(data, tmp_path):
    recs = [_excerpt(load_mrclam_robot(data / "mrclam" / "MRCLAM_Dataset7", k), 20.0) for k in (1, 4)]
    out = write_recordings(recs, tmp_path / "all")
    assert sorted(p.name for p in out.iterdir()) == ["robot1", "robot4"]
    for a, b in zip(recs, read_recordings(out), strict=True):
        assert_same(a, b)


def test_hand_written_minimal_index(tmp_path):
    folder = tmp_path / "mine"
    (folder / "streams").mkdir(parents=True)
    (folder / "recording.json").write_text(
        json.dumps({"name": "myrun", "streams": ["velocity", "landmarks"]})
    )
    (folder / "streams" / "velocity.csv").write_text("t,v,omega\n0.0,0.1,0.0\n0.5,0.2,0.01\n")
    (folder / "streams" / "landmarks.csv").write_text("t,id,range,bearing,pos_0,pos_1\n0.2,4,1.5,0.3,1,2\n")
    (folder / "landmarks.csv").write_text("id,x,y,var_x,cov_xy,var_y\n4,1.0,2.0,0.01,0.001,0.02\n")
    rec = read_recording(folder)
    assert rec.name == "myrun" and rec.groundtruth is None and rec.beacons is None
    np.testing.assert_array_equal(rec["velocity"]["omega"], [0.0, 0.01])
    obs = rec["landmarks"]
    assert obs["id"].dtype == np.int64 and obs["id"].tolist() == [4]
    assert obs["pos"].shape == (1, 2)
    np.testing.assert_array_equal(rec.landmarks.cov[0], [[0.01, 0.001], [0.001, 0.02]])
