"""``locmap run --list`` grouped by topic, ``locmap datasets info`` as a table (``--json`` for machines)."""

from __future__ import annotations

import json

import numpy as np

from locmap.cli import main
from locmap.data.disk import write_recording
from locmap.data.recording import LandmarkMap, Recording, Stream
from locmap.data.trajectory import Trajectory
from locmap.pipelines import registry


def _groups(text: str) -> dict[str, list[str]]:
    """Heading -> the pipeline names listed under it."""
    groups, heading = {}, None
    for line in text.splitlines():
        if line and not line.startswith(" "):
            heading = line
            groups[heading] = []
        elif line.strip():
            groups[heading].append(line.split()[0])
    return groups


def test_run_list_groups_the_pipelines_under_their_topics_in_order(capsys):
    assert main(["run", "--list"]) == 0
    groups = _groups(capsys.readouterr().out)
    headings = [registry.TOPICS[e.topic] for e in registry.TABLE.values()]
    assert list(groups) == [h for h in registry.TOPICS.values() if h in headings]  # TOPICS' order
    assert "ekf-localization" in groups["Localization on a known map"]
    assert {"ekf-slam", "fastslam", "graph-slam"} <= set(groups["SLAM"])
    assert {"gnss-spp", "gnss-wls", "trilateration"} <= set(groups["Positioning and GNSS"])
    assert {"strapdown", "gnss-ins"} <= set(groups["Inertial navigation"])
    for names in groups.values():
        assert names == sorted(names)
    assert sorted(n for names in groups.values() for n in names) == sorted(registry.TABLE)


def test_run_list_json_gives_name_topic_and_summary(capsys):
    assert main(["run", "--list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["name"]: (r["topic"], r["summary"]) for r in rows} == {
        n: (e.topic, e.summary) for n, e in registry.TABLE.items()
    }


def test_every_registered_topic_has_a_heading_and_entries_without_one_are_other():
    assert all(e.topic in registry.TOPICS for e in registry.TABLE.values())
    assert registry.Entry("m", "a summary").topic == "other"  # rows written before topics still build


def _recording() -> Recording:
    t = np.linspace(100.0, 110.0, 51)  # 51 events over 10 s: 5 Hz
    lm = LandmarkMap(np.array([1, 2, 3]), np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]]))
    truth = Trajectory.from_planar(t[:21], np.zeros((21, 3)))
    return Recording(
        "toy",
        {
            "velocity": Stream(t, {"v": np.ones_like(t), "omega": np.zeros_like(t)}),
            "landmarks": Stream(
                t[::10], {"id": np.ones(6, int), "range": np.ones(6), "bearing": np.zeros(6)}
            ),
        },
        landmarks=lm,
        groundtruth=truth,
        metadata={"clock": "seconds of the toy's clock"},
    )


def test_datasets_info_prints_a_table_of_streams_and_json_on_request(tmp_path, capsys):
    folder = write_recording(_recording(), tmp_path / "toy")
    assert main(["datasets", "info", str(folder)]) == 0
    text = capsys.readouterr().out
    assert not text.lstrip().startswith("{")
    lines = [line.split() for line in text.splitlines()]
    assert ["velocity", "51", "5"] in lines  # events, rate [Hz]
    assert ["landmarks", "6", "0.5"] in lines
    assert "toy: 10.0 s of data, from t = 100.000 s (seconds of the toy's clock)" in text
    assert "ground truth: 21 poses, +0.0 s to +4.0 s from the start" in text
    assert "map: 3 landmarks, 0 beacons" in text
    assert main(["datasets", "info", str(folder), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["streams"]["velocity"] == {"events": 51, "rate_hz": 5.0}
    assert out["landmarks"] == 3 and out["groundtruth_poses"] == 21


def test_datasets_info_of_a_graph_counts_its_lines(tmp_path, capsys):
    g = tmp_path / "tiny.g2o"
    g.write_text("VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n")
    assert main(["datasets", "info", str(g)]) == 0
    lines = [line.split() for line in capsys.readouterr().out.splitlines()]
    assert ["VERTEX_SE2", "2"] in lines and ["EDGE_SE2", "1"] in lines
    assert ["2", "vertices,", "1", "edges"] in lines
