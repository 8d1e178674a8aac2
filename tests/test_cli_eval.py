"""`locmap eval` as evo users expect it: positional files, recognized formats, -a/-s/-r, time offsets, plots,
saved results and their comparison."""

from __future__ import annotations

import json

import numpy as np
import pytest

from locmap.cli import main
from locmap.data.formats.tum import write_tum
from locmap.data.trajectory import Trajectory


def _kitti(data):
    d = data / "trajectories"
    return str(d / "KITTI_00_gt.txt"), str(d / "KITTI_00_ORB.txt")


def test_kitti_sim3_ape_prints_units_and_the_matched_count(data, capsys):
    assert main(["eval", "ape", *_kitti(data), "-a", "-s"]) == 0
    out = capsys.readouterr().out
    assert "rmse  0.937709 m" in out and "4541 matched poses" in out and "sse" in out


def test_a_kitti_file_read_as_tum_suggests_the_format(data, capsys):
    assert main(["eval", "ape", *_kitti(data), "--format", "tum"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--format kitti" in err and len(err.splitlines()) == 1


def test_align_and_evo_flags_do_not_mix(data, capsys):
    assert main(["eval", "ape", *_kitti(data), "-a", "--align", "se3"]) == 2
    assert "not both" in capsys.readouterr().err


def _line(tmp_path, name, shift=0.0, dt=0.0):
    t = np.arange(50.0)
    poses = np.column_stack([t, np.zeros(50), np.zeros(50)])
    poses[:, 0] += shift
    path = tmp_path / name
    write_tum(path, Trajectory.from_planar(t + dt, poses))
    return str(path)


def test_time_offset_and_max_diff_match_shifted_stamps(tmp_path, capsys):
    ref = _line(tmp_path, "ref.tum")
    est = _line(tmp_path, "est.tum", shift=0.0, dt=0.5)  # the same poses stamped 0.5 s late
    assert main(["eval", "ape", ref, est, "--json"]) == 2  # nothing within 0.01 s
    capsys.readouterr()
    assert main(["eval", "ape", ref, est, "--t-offset", "-0.5", "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["rmse"] == pytest.approx(0.0, abs=1e-12) and stats["matched"] == 50
    assert main(["eval", "ape", ref, est, "--t-max-diff", "0.6", "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)  # each pose paired with its own, 0.5 s apart
    assert stats["matched"] == 50 and stats["rmse"] == pytest.approx(0.0, abs=1e-12)


def test_plot_save_and_compare_results(tmp_path, capsys):
    ref = _line(tmp_path, "ref.tum")
    near = _line(tmp_path, "near.tum", shift=0.1)
    far = _line(tmp_path, "far.tum", shift=0.3)
    plots = tmp_path / "plots"
    assert (
        main(
            [
                "eval",
                "ape",
                ref,
                near,
                "--save-results",
                str(tmp_path / "near.json"),
                "--plot",
                "--plot-dir",
                str(plots),
            ]
        )
        == 0
    )
    assert (
        main(["eval", "ape", "--ref", ref, "--est", far, "--save-results", str(tmp_path / "far.json")]) == 0
    )
    for name in ("eval.html", "eval_trajectories.png", "eval_errors.png", "eval_colored.png"):
        assert (plots / name).stat().st_size > 0, name
    saved = json.loads((tmp_path / "near.json").read_text())
    assert saved["format"] == "locmap-eval-result" and saved["stats"]["rmse"] == pytest.approx(0.1)
    assert len(saved["errors"]) == len(saved["t"]) == 50
    capsys.readouterr()
    assert main(["eval", "res", str(tmp_path / "near.json"), str(tmp_path / "far.json"), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["result"] for r in rows] == ["near", "far"]
    assert [r["rmse"] for r in rows] == pytest.approx([0.1, 0.3])
    assert main(["eval", "res", ref]) == 2  # a trajectory is not a saved result


def test_rotation_relation_in_degrees(tmp_path, capsys):
    t = np.arange(20.0)
    ref = tmp_path / "ref.tum"
    est = tmp_path / "est.tum"
    poses = np.column_stack([t, t, np.zeros(20)])
    write_tum(ref, Trajectory.from_planar(t, poses))
    poses[:, 2] = np.deg2rad(3.0)
    write_tum(est, Trajectory.from_planar(t, poses))
    assert main(["eval", "ape", str(ref), str(est), "-r", "angle_deg", "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["rmse"] == pytest.approx(3.0) and stats["unit"] == "deg"
