"""The dataset registry: names, search path, format detection, loading by name or path, info."""

from __future__ import annotations

import json

import numpy as np
import pytest

from locmap.data import datasets
from locmap.data.datasets import (
    DATASETS,
    detect_format,
    info,
    list_datasets,
    load_graph,
    load_recording,
    resolve,
)
from locmap.data.disk import write_recording, write_recordings
from locmap.data.recording import Recording
from locmap.errors import SettingsError

NAMES = [
    "mrclam1",
    "mrclam7",
    "victoria-park",
    "victoria-park-graph",
    "plaza1",
    "intel-log",
    "aces-log",
    "fr079-log",
    "mines1",
    "m3500",
    "manhattan",
    "intel-graph",
    "sphere2500",
    "garage",
    "android2021",
    "android2023",
    "rinex0759",
    "planetary3",
    "bunny",
]
FORMAT_OF = {
    "mrclam1": "mrclam",
    "mrclam7": "mrclam",
    "victoria-park": "victoria-park",
    "plaza1": "plaza",
    "intel-log": "carmen",
    "aces-log": "carmen",
    "fr079-log": "carmen",
    "mines1": "mines",
    "victoria-park-graph": "graph",
    "m3500": "graph",
    "manhattan": "graph",
    "intel-graph": "graph",
    "sphere2500": "graph",
    "garage": "graph",
    "android2023": "android-gnss",
    "planetary3": "planetary",
    "rinex0759": "rinex",
}


def test_names_and_kinds():
    assert list(DATASETS) == NAMES
    assert {d.kind for d in DATASETS.values()} == {"recording", "graph", "imu", "pointcloud"}
    assert DATASETS["m3500"].path.endswith("input_M3500_g2o.g2o")
    assert DATASETS["garage"].path.endswith("parking-garage.g2o")
    assert DATASETS["manhattan"].path.endswith("manhattan.g2o")
    assert all(d.description and "\n" not in d.description for d in DATASETS.values())


def test_list_shows_every_present_dataset_found(data):
    rows = list_datasets(data)
    assert [r.name for r in rows] == NAMES
    for r in rows:
        assert r.found, r.name
        assert r.path == data / DATASETS[r.name].path and r.path.exists()
        assert r._asdict()["kind"] == DATASETS[r.name].kind


def test_resolve_by_name_and_by_path(data, tmp_path):
    assert resolve("mrclam7", data) == data / "mrclam" / "MRCLAM_Dataset7"
    p = data / "plaza"
    assert resolve(p) == p and resolve(str(p)) == p
    with pytest.raises(SettingsError, match="neither a known dataset nor an existing path.*mrclam7"):
        resolve("mrclam77")
    with pytest.raises(SettingsError, match="neither a known dataset"):
        resolve(tmp_path / "missing")


def test_search_order_data_dir_then_env_then_shared(data, tmp_path, monkeypatch):
    mine = tmp_path / "mine"
    (mine / "plaza").mkdir(parents=True)
    env = tmp_path / "env"
    (env / "victoria_park").mkdir(parents=True)
    (env / "plaza").mkdir(parents=True)
    monkeypatch.setenv("LOCMAP_DATA", str(env))
    assert resolve("plaza1", mine) == mine / "plaza"  # --data-dir first
    assert resolve("plaza1") == env / "plaza"  # then LOCMAP_DATA
    assert resolve("victoria-park", mine) == env / "victoria_park"
    assert resolve("mrclam7", mine).samefile(data / "mrclam" / "MRCLAM_Dataset7")  # then ../shared/data


def test_missing_dataset_says_where_it_looked(tmp_path, monkeypatch):
    monkeypatch.setattr(datasets, "data_dirs", lambda explicit=None: [tmp_path / "a", tmp_path / "b"])
    with pytest.raises(SettingsError, match=r"'mrclam7' .* not found; looked in: .*a, .*b"):
        resolve("mrclam7")
    assert not any(r.found for r in list_datasets())


@pytest.mark.parametrize("name", list(FORMAT_OF))
def test_detect_format_of_each_dataset(data, name):
    assert detect_format(data / DATASETS[name].path) == FORMAT_OF[name]


def test_detect_format_from_content(tmp_path):
    (tmp_path / "odo.txt").write_text("# comment\nODOM 0 0 0 0 0 0 0.1 host 0.1\n")
    assert detect_format(tmp_path / "odo.txt") == "carmen"
    (tmp_path / "graph.txt").write_text("\nVERTEX2 0 0 0 0\nEDGE2 0 1 1 0 0 1 0 1 1 0 0\n")
    assert detect_format(tmp_path / "graph.txt") == "graph"
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    with pytest.raises(SettingsError, match="not a dataset locmap recognizes"):
        detect_format(tmp_path / "other.csv")
    with pytest.raises(SettingsError, match="not a dataset locmap recognizes"):
        detect_format(tmp_path)


def test_load_mrclam_by_name(data):
    all_robots = load_recording("mrclam7", data_dir=data)
    assert isinstance(all_robots, list) and [r.metadata["robot"] for r in all_robots] == [1, 2, 3, 4, 5]
    assert [r.name for r in load_recording("mrclam7", robot="all", data_dir=data)] == [
        r.name for r in all_robots
    ]
    rec = load_recording("mrclam7", robot=2, data_dir=data)
    assert isinstance(rec, Recording) and rec.metadata["robot"] == 2
    assert len(rec["velocity"]) == len(np.loadtxt(data / "mrclam/MRCLAM_Dataset7/Robot2_Odometry.dat"))
    with pytest.raises(SettingsError, match="no robot 9"):
        load_recording("mrclam7", robot=9, data_dir=data)
    with pytest.raises(SettingsError, match="robot must be a number"):
        load_recording("mrclam7", robot="two", data_dir=data)
    with pytest.raises(SettingsError, match="only Plaza and RINEX folders hold several runs"):
        load_recording("mrclam7", robot=1, run="Plaza1", data_dir=data)


def test_load_single_robot_datasets_by_name_and_path(data):
    rec = load_recording("plaza1", data_dir=data)
    assert rec.name == "Plaza1" and len(rec["beacons"]) == 3529
    assert load_recording(data / "plaza", run="Plaza1").name == "Plaza1"
    assert load_recording("plaza1", robot="all", data_dir=data)[0].name == "Plaza1"
    with pytest.raises(SettingsError, match="no robot 2"):
        load_recording("plaza1", robot=2, data_dir=data)
    vp = load_recording(data / "victoria_park")
    assert len(vp["detections"]) == 7249


def test_converted_folders_load_back(data, tmp_path):
    rec = load_recording("plaza1", data_dir=data).between(4000.0, 4060.0)
    write_recording(rec, tmp_path / "one")
    assert detect_format(tmp_path / "one") == "recording"
    back = load_recording(tmp_path / "one")
    np.testing.assert_array_equal(back["beacons"]["range"], rec["beacons"]["range"])
    robots = [r.between(r.span[0], r.span[0] + 10.0) for r in load_recording("mrclam7", data_dir=data)]
    write_recordings(robots, tmp_path / "all")
    assert detect_format(tmp_path / "all") == "recordings"
    assert len(load_recording(tmp_path / "all")) == 5
    r3 = load_recording(tmp_path / "all", robot=3)
    np.testing.assert_array_equal(r3["velocity"].t, robots[2]["velocity"].t)


@pytest.mark.parametrize("name", ["bunny"])
def test_later_loaders_are_not_available_yet(data, name):
    with pytest.raises(SettingsError, match="not available yet"):
        load_recording(name, data_dir=data)
    summary = info(name, data_dir=data)
    assert summary["loader"] == "not available yet" and summary["files"]


def test_graphs_are_not_recordings(data):
    with pytest.raises(SettingsError, match="pose graph, not a recording"):
        load_recording("m3500", data_dir=data)
    with pytest.raises(SettingsError, match="pose graph, not a recording"):
        load_recording(data / "posegraph" / "intel.g2o")
    with pytest.raises(SettingsError, match="not a pose graph"):
        load_graph("plaza1", data_dir=data)


def test_info_of_a_recording(data):
    summary = info("mrclam7", data_dir=data)
    json.dumps(summary)
    assert summary["dataset"] == "mrclam7" and summary["format"] == "mrclam"
    robots = summary["recordings"]
    assert len(robots) == 5
    raw = np.loadtxt(data / "mrclam/MRCLAM_Dataset7/Robot1_Odometry.dat")
    v = robots[0]["streams"]["velocity"]
    assert v["events"] == len(raw)
    assert v["rate_hz"] == pytest.approx((len(raw) - 1) / (raw[-1, 0] - raw[0, 0]))
    assert robots[0]["landmarks"] == 15 and robots[0]["groundtruth_poses"] > 50000
    one = info("plaza1", data_dir=data)
    assert one["beacons"] == 4 and one["streams"]["increments"]["events"] == 9657
    assert info("mrclam1", data_dir=data, robot=1)["groundtruth_poses"] == 0


def test_info_of_a_graph(data):
    summary = info("m3500", data_dir=data)
    lines = (data / DATASETS["m3500"].path).read_text().splitlines()
    assert summary["vertices"] == sum(line.startswith("VERTEX_SE2 ") for line in lines) == 3500
    assert summary["edges"] == sum(line.startswith("EDGE_SE2 ") for line in lines)
    assert info("victoria-park-graph", data_dir=data)["edges"] == 10608


def test_other_readers_by_name(data):
    assert "scans" in load_recording("aces-log", data_dir=data)
    assert "ticks" in load_recording("mines1", robot=1, data_dir=data)
    assert type(load_graph("manhattan", data_dir=data)).__name__ == "PoseGraph"
    assert type(load_graph(data / "victoria_park" / "gtsam_victoria_park.txt")).__name__ == "PoseGraph"
