"""CARMEN logs: scan and beam counts, poses and odometry against the raw lines, ROBOTLASER1, errors."""

from __future__ import annotations

import gzip

import numpy as np
import pytest

from locmap.data.loaders.carmen import load_carmen
from locmap.errors import FormatError

LOGS = {"intel": 180, "aces": 180, "freiburg-079": 360}


def _raw(path):
    """FLASER and ODOM token lists in file order, read independently of the loader."""
    flaser, odom, after_flaser = [], [], []
    previous = None
    with gzip.open(path, "rt") as f:
        for line in f:
            tokens = line.split()
            if tokens and tokens[0] == "FLASER":
                flaser.append(tokens)
            elif tokens and tokens[0] == "ODOM":
                odom.append(tokens)
                after_flaser.append(previous == "FLASER")
            previous = tokens[0] if tokens else None
    return flaser, odom, after_flaser


@pytest.fixture(scope="module", params=sorted(LOGS))
def log(request, data):
    path = data / "carmen" / f"{request.param}-corrected.log.gz"
    return request.param, load_carmen(path), _raw(path)


def test_scan_and_beam_counts(log):
    name, rec, (flaser, _, _) = log
    scans = rec["scans"]
    assert len(scans) == len(flaser) == len(rec.groundtruth)
    assert {int(t[1]) for t in flaser} == {LOGS[name]}
    np.testing.assert_array_equal(np.diff(scans.offsets), [int(t[1]) for t in flaser])
    for k in (0, len(flaser) // 2, len(flaser) - 1):
        n = int(flaser[k][1])
        np.testing.assert_array_equal(scans.row(k)["ranges"], np.array(flaser[k][2 : 2 + n], dtype=float))
        np.testing.assert_array_equal(scans["pose"][k], np.array(flaser[k][2 + n : 5 + n], dtype=float))
        np.testing.assert_allclose(rec.groundtruth.planar[k], scans["pose"][k], atol=1e-12)


def test_scan_angles_follow_carmen(log):
    name, rec, _ = log
    scans = rec["scans"]
    np.testing.assert_array_equal(scans["angle_min"], -np.pi / 2)
    step = np.deg2rad(0.5 if LOGS[name] == 360 else 1.0)
    np.testing.assert_allclose(scans["angle_increment"], step, rtol=1e-15)
    last = scans["angle_min"][0] + (LOGS[name] - 1) * scans["angle_increment"][0]
    assert last < np.pi / 2 and np.isclose(last, np.pi / 2 - step)


def test_odometry_drops_the_echoes_of_corrected_poses(log):
    _, rec, (flaser, odom, after_flaser) = log
    o = rec["odometry_pose"]
    assert rec.metadata["odometry_echoes_dropped"] == sum(after_flaser) == len(flaser)
    assert len(o) == len(odom) - len(flaser)
    raw = [t for t, echo in zip(odom, after_flaser, strict=True) if not echo]
    np.testing.assert_array_equal(o["x"][:50], [float(t[1]) for t in raw[:50]])
    np.testing.assert_array_equal(o["theta"][-50:], [float(t[3]) for t in raw[-50:]])
    assert np.all(np.diff(o.t) >= 0) and np.all(o.t > 0)


def test_backward_times_are_raised_and_counted(log):
    _, rec, (flaser, _, _) = log
    raw = np.array([float(t[int(t[1]) + 8]) for t in flaser])
    late = int(np.sum(raw[1:] < np.maximum.accumulate(raw)[:-1]))
    assert rec.metadata["retimed"]["scans"] == late
    np.testing.assert_allclose(rec["scans"].t, np.maximum.accumulate(raw), rtol=0, atol=1e-4)
    assert np.all(np.diff(rec["scans"].t) > 0)


def test_intel_log_goes_back_in_time(data):
    rec = load_carmen(data / "carmen" / "intel-corrected.log.gz")
    assert rec.metadata["retimed"]["scans"] > 0 and rec.metadata["retimed"]["odometry_pose"] > 0
    assert rec.metadata["skipped_messages"] == {"NEFF": 910}


def test_plain_text_and_robotlaser1(tmp_path):
    ranges = " ".join(["1.5"] * 5)
    text = (
        "# a comment\nPARAM robot_frontlaser_offset 0.1 host 0\n"
        f"ROBOTLASER1 0 -1.0 2.0 0.5 80 0.01 0 5 {ranges} 2 7 8 "
        "1 2 0.3 1.1 2.1 0.31 0 0 0 0 0 10.5 host 10.6\n"
        "ODOM 1 2 0.3 0 0 0 0 host 0\nODOM 1.2 2 0.3 0 0 0 10.7 host 10.7\nTRUEPOS 1 2 3\n"
    )
    p = tmp_path / "small.log"
    p.write_text(text)
    rec = load_carmen(p)
    s = rec["scans"]
    assert len(s) == 1 and s["angle_min"][0] == -1.0 and s["angle_increment"][0] == 0.5
    np.testing.assert_array_equal(s["ranges"], [1.5] * 5)
    np.testing.assert_array_equal(s["pose"][0], [1, 2, 0.3])
    np.testing.assert_array_equal(s["odom"][0], [1.1, 2.1, 0.31])
    # the ODOM right after the scan repeats its pose: an echo, dropped; the next one is odometry
    assert s.t[0] == 10.5 and rec.metadata["odometry_echoes_dropped"] == 1
    np.testing.assert_array_equal(rec["odometry_pose"]["x"], [1.2])
    assert rec.metadata["params"] == {"robot_frontlaser_offset": "0.1"}
    assert rec.metadata["skipped_messages"] == {"TRUEPOS": 1}


@pytest.mark.parametrize(
    "line, message",
    [
        ("FLASER 3 1 2 3 0 0 0 0 0 0 5.0 host\n", "FLASER with 3 readings needs 13 fields"),
        ("FLASER x 1\n", "number of readings"),
        ("FLASER 2 1 zz 0 0 0 0 0 0 5.0 host 5.0\n", "expected a finite number, got 'zz'"),
        ("ODOM 1 2 3 0 0 0 5.0 host\n", "ODOM needs 9 fields"),
        ("\x01\x02 1 2\n", "expected a tag"),
        ("ROBOTLASER1 0 -1 2 0.5 80 0.01 0 9 1 2\n", "before its remission count"),
    ],
)
def test_malformed_lines_name_the_line(tmp_path, line, message):
    p = tmp_path / "bad.log"
    p.write_text("ODOM 0 0 0 0 0 0 1.0 host 1.0\n" + line)
    with pytest.raises(FormatError, match=message) as e:
        load_carmen(p)
    assert e.value.line == 2


def test_a_log_without_data_is_an_error(tmp_path):
    p = tmp_path / "empty.log.gz"
    p.write_bytes(gzip.compress(b"# nothing\nPARAM a b\n"))
    with pytest.raises(FormatError, match="no FLASER"):
        load_carmen(p)
    p.write_bytes(gzip.compress(b"ODOM 0 0 0 0 0 0 1 h 1\n")[:-6])
    with pytest.raises(FormatError, match="gzip"):
        load_carmen(p)
