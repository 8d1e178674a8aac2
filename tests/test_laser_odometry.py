"""The laser-odometry pipeline: raw odometry increments from CARMEN's resets (closed form), the corrected
poses never reaching the estimate, the MINES tick increments, and ICP odometry on an Intel lab excerpt."""

from __future__ import annotations

import json

import numpy as np
import pytest

from locmap.data.loaders.carmen import load_carmen
from locmap.data.recording import Recording, Stream
from locmap.geometry import se2
from locmap.geometry.angles import wrap
from locmap.pipelines.laser_odometry import odometry_increments
from locmap.pipelines.registry import get
from locmap.pipelines.runner import score_result

PIPELINE = get("laser-odometry")


def flaser(pose, t):
    x, y, th = pose
    return f"FLASER 3 1.0 2.0 3.0 {x} {y} {th} {x} {y} {th} {t} host {t}\n"


def odom(pose, t):
    return f"ODOM {pose[0]} {pose[1]} {pose[2]} 0 0 0 {t} host {t}\n"


def test_increment_is_the_last_odom_after_the_reset(tmp_path):
    """Scan 0 at A, reset to A, raw ODOMs B1, B2; scan 1 at the corrected C, reset to C, no ODOM; scan 2 at D,
    reset to D, raw E; scan 3. Increments: A^-1 B2, zero, D^-1 E."""
    A, B1, B2 = [0.0, 0.0, 0.0], [0.3, 0.0, 0.1], [0.5, 0.1, 0.2]
    C, D, E = [0.6, 0.2, 0.3], [1.0, 1.0, 1.0], [1.2, 1.1, 0.8]
    lines = [odom([9, 9, 9], 0.1), flaser(A, 1.0), odom(A, 0), odom(B1, 1.5), odom(B2, 1.9), flaser(C, 2.0),
             odom(C, 1.28e-153), flaser(D, 3.0), odom(D, 0), odom(E, 3.5), flaser(E, 4.0)]  # fmt: skip
    text = "".join(lines)
    path = tmp_path / "tiny.log"
    path.write_text(text)
    inc = load_carmen(path)["scans"]["odometry_increment"]
    expected = [np.zeros(3), se2.relative(np.array(A), np.array(B2)), np.zeros(3), se2.relative(np.array(D),
                np.array(E))]  # fmt: skip
    np.testing.assert_allclose(inc, expected, atol=1e-12)


def test_mines_ticks_give_the_differential_drive_increment():
    """Equal ticks: straight by d = 2 pi r n / 4000; opposite ticks (-d/2, +d/2): a turn in place by d / b."""
    r, b, tpr = 0.077, 0.33, 4000
    t = np.arange(3.0)
    ticks = Stream(t, {"left": np.array([0, 400, 200]), "right": np.array([0, 400, 600])})
    scans = Stream(t, {"angle_min": np.zeros(3), "angle_increment": np.full(3, 0.1)})
    meta = {"wheel_radius_m": r, "wheel_base_m": b, "ticks_per_revolution": tpr}
    inc = odometry_increments(Recording("m", {"ticks": ticks, "scans": scans}, metadata=meta), {})
    d = 2 * np.pi * r * 400 / tpr
    np.testing.assert_allclose(inc, [[0, 0, 0], [d, 0, 0], [0, 0, d / b]], atol=1e-12)


@pytest.fixture(scope="module")
def intel(data):
    rec = load_carmen(data / "carmen" / "intel-corrected.log.gz")
    return rec.between(rec.span[0], rec["scans"].t[120])


def test_corrected_poses_never_reach_the_estimate(intel):
    """Replacing every absolute pose the log carries (scan poses, their odometry fields, the ODOM stream, the
    ground truth) by noise leaves the estimate unchanged to the bit."""
    rec = intel.between(intel.span[0], intel["scans"].t[30])
    rng = np.random.default_rng(0)
    s = rec["scans"]
    noise = {k: rng.normal(size=s[k].shape) for k in ("pose", "odom")}
    scans = Stream(s.t, {**s.fields, **noise}, s.ragged, s.offsets)
    o = rec["odometry_pose"]
    odometry = Stream(o.t, {k: rng.normal(size=len(o)) for k in ("x", "y", "theta")})
    scrambled = Recording(rec.name, {"scans": scans, "odometry_pose": odometry}, metadata=rec.metadata)
    settings = PIPELINE.resolve({"mode": "scan-to-scan"})
    a = PIPELINE.run(rec, settings, None, None)
    b = PIPELINE.run(scrambled, settings, None, None)
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.cov, b.cov)


def test_scan_to_map_beats_the_raw_odometry_on_intel(intel):
    """120 scans (a median 0.67 m and 22 deg apart). The raw increments are a median 5.3 cm / 2.5 deg off
    the corrected motion; ICP to the local map brings that within 3 cm / 0.5 deg (the corrected poses are
    themselves a scan-matching estimate), with a heading variance that grows along the path."""
    result = PIPELINE.run(intel, PIPELINE.resolve({}), None, None)
    assert result.frame == "odom" and result.alignment == "origin" and result.kind == "pose2"
    m = score_result(result, intel.groundtruth).metrics
    rpe = m["rpe_1_frame"]
    assert rpe["pairs"] == len(intel["scans"]) - 1
    assert rpe["translation_median_m"] < 0.03 and np.degrees(rpe["rotation_median_rad"]) < 0.5
    inc = intel["scans"]["odometry_increment"][1:]
    truth = se2.relative(intel["scans"]["pose"][:-1], intel["scans"]["pose"][1:])
    raw = inc - truth
    assert rpe["translation_median_m"] < 0.6 * np.median(np.hypot(*raw[:, :2].T))
    assert rpe["rotation_median_rad"] < 0.2 * np.median(np.abs(wrap(raw[:, 2])))
    heading_var = result.cov[:, 2, 2]  # grows by each increment's heading variance (J rows 3 are e_theta)
    assert heading_var[0] == 0 and np.all(np.diff(heading_var) > 0)
    cloud = result.point_clouds["map"]
    assert cloud.shape[1] == 3 and np.all(cloud[:, 2] == 0) and len(cloud) > 1000


def test_locmap_run_writes_the_map_and_the_odometry_scores(data, tmp_path, capsys):
    """``locmap run laser-odometry`` on 200 s of the Intel log: the run folder holds map.ply (the final map,
    z = 0) and metrics.json the RPE at one scan over every consecutive pair of scans."""
    from locmap.cli import main
    from locmap.data.formats.ply import read_ply

    out = tmp_path / "run"
    args = ["run", "laser-odometry", "--dataset", "intel-log", "--data-dir", str(data), "--duration", "200"]
    assert main([*args, "--out", str(out), "--no-report", "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    scans = int(
        np.sum(load_carmen(data / "carmen" / "intel-corrected.log.gz")["scans"].t <= metrics_end(out))
    )
    assert metrics["rpe_1_frame"]["pairs"] == scans - 1
    assert metrics["rpe_1_frame"]["translation_median_m"] < 0.05
    cloud = read_ply(out / "map.ply").xyz
    assert len(cloud) > 500 and np.all(cloud[:, 2] == 0)


def metrics_end(folder) -> float:
    """The last estimate time in a run folder's estimate.tum."""
    return float(np.loadtxt(folder / "estimate.tum", ndmin=2)[-1, 0])
