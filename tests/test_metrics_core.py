"""Error statistics, RPE pair selection, heading errors and evaluate's option checks, against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.formats.tum import write_tum
from locmap.data.trajectory import Trajectory
from locmap.errors import InputError, SettingsError
from locmap.evaluation.metrics import (
    ape,
    evaluate,
    heading_errors,
    pairs_by_frames,
    pairs_by_path,
    rpe,
    statistics,
)


def test_statistics_closed_form():
    stats = statistics([3.0, 4.0, 0.0, 1.0])
    assert stats == {
        "rmse": pytest.approx(np.sqrt(26 / 4)),
        "mean": 2.0,
        "median": 2.0,
        "std": pytest.approx(np.sqrt(10 / 4)),
        "min": 0.0,
        "max": 4.0,
    }
    with pytest.raises(InputError, match="empty"):
        statistics([])


def test_pairs_by_frames():
    assert pairs_by_frames(7, 3).tolist() == [[0, 3], [3, 6]]
    assert pairs_by_frames(5, 3, all_pairs=True).tolist() == [[0, 3], [1, 4]]
    for bad in (0, 1.5, -2, True):
        with pytest.raises(InputError, match="positive integer"):
            pairs_by_frames(5, bad)


def test_pairs_by_path():
    distances = np.array([0.0, 0.4, 0.8, 1.2, 1.6, 2.0, 2.4, 3.5])
    # consecutive: the path since the last chosen pose reaches 1 m at 1.2, then at 2.4 (1.2 since), then 3.5
    assert pairs_by_path(distances, 1.0).tolist() == [[0, 3], [3, 6], [6, 7]]
    # all pairs: nearest to 1 m from each pose, kept within 0.1 m (0.8 and 1.2 from pose 0 tie: the first)
    got = pairs_by_path(distances, 1.0, tol=0.25, all_pairs=True).tolist()
    assert got == [[0, 2], [1, 3], [2, 4], [3, 5], [4, 6], [6, 7]]
    with pytest.raises(InputError, match="positive number"):
        pairs_by_path(distances, 0.0)


def test_rpe_of_a_constant_odometry_scale_error():
    # the estimate steps 1.1 m where the truth steps 1 m, on a circle: each frame-pair error is 0.1 m
    n, radius = 50, 10.0
    angle = np.arange(n) / radius
    t = np.arange(float(n))
    ref = Trajectory.from_planar(
        t, np.column_stack([radius * np.sin(angle), radius * (1 - np.cos(angle)), angle])
    )
    est = Trajectory(t, 1.1 * ref.xyz, ref.quat)
    chord = 2 * radius * np.sin(0.5 / radius)
    result = rpe(ref, est, 1, "frames")
    assert np.allclose(result.errors, 0.1 * chord) and np.array_equal(result.t, t[1:])
    assert rpe(ref, est, 1, "frames", align="sim3").stats["max"] < 1e-12
    assert np.allclose(ape(ref, est).errors, 0.1 * np.linalg.norm(ref.xyz, axis=1))
    with pytest.raises(InputError, match="delta_unit"):
        rpe(ref, est, 1, "seconds")


def test_heading_errors_wrap_and_follow_se2_alignment():
    t = np.arange(4.0)
    ref = Trajectory.from_planar(t, [[0, 0, 3.0], [1, 0, -3.0], [1, 1, 0.0], [0, 1, 1.5]])
    est = Trajectory.from_planar(t, [[0, 0, -3.0], [1, 0, 3.0], [1, 1, 0.1], [0, 1, 1.4]])
    result = heading_errors(ref, est)
    assert np.allclose(result.errors, [2 * np.pi - 6.0, 6.0 - 2 * np.pi, 0.1, -0.1])
    turned = Trajectory.from_planar(
        t,
        np.column_stack(
            [-ref.planar[:, 1], ref.planar[:, 0], ref.planar[:, 2] + np.pi / 2]
        ),  # turned 90 degrees
    )
    assert np.allclose(heading_errors(ref, turned, align="se2").errors, 0.0, atol=1e-12)


def test_evaluate_checks_its_options(tmp_path):
    traj = Trajectory.from_planar(
        np.arange(10.0), np.column_stack([np.arange(10.0), np.zeros(10), np.zeros(10)])
    )
    path = tmp_path / "traj.txt"
    write_tum(path, traj)
    assert evaluate("ape", path, path)[0]["max"] == 0.0
    assert evaluate("rpe", path, path, delta=2.0, delta_unit="m")[0]["rmse"] == 0.0
    for kwargs, name in (
        ({"kind": "ate"}, "kind"),
        ({"fmt": "csv"}, "format"),
        ({"align": "sim2"}, "align"),
        ({"delta_unit": "s"}, "delta-unit"),
    ):
        with pytest.raises(SettingsError, match=name):
            evaluate(**{"kind": "ape", "ref_path": path, "est_path": path, **kwargs})
