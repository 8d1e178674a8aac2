"""The run-folder contract and the CLI's handling of user mistakes."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from locmap.cli import main
from locmap.data.recording import Recording, Stream
from locmap.data.trajectory import Trajectory
from locmap.errors import SettingsError
from locmap.pipelines.base import Pipeline, Result, Setting, parse_assignment
from locmap.pipelines.kinds import Number
from locmap.pipelines.runner import run


def _recording():
    t = np.linspace(0.0, 10.0, 101)
    truth = np.column_stack([t, 0.5 * t, np.full_like(t, 0.3)])
    return Recording(
        "line",
        {"velocity": Stream(t, {"v": np.ones_like(t), "omega": np.zeros_like(t)})},
        groundtruth=Trajectory.from_planar(t, truth),
    )


def _offset_pipeline(fail=False):
    """Estimates the truth plus a known constant offset, so every metric has a closed form."""

    def run_fn(rec, settings, rng, progress):
        if fail:
            raise SettingsError("deliberate failure")
        t = rec.groundtruth.t[::2]
        mean = rec.groundtruth.planar[::2] + np.array([settings["dx"], 0.0, 0.0])
        cov = np.tile(np.diag([0.01, 0.01, 0.001]), (len(t), 1, 1))
        return Result(t, mean, cov, counters={"used": len(t)})

    return Pipeline(
        "offset", "truth plus an offset", (Setting("dx", 0.3, "m", "offset in x", Number()),), run_fn
    )


def test_run_writes_contract_with_closed_form_metrics(tmp_path):
    out = tmp_path / "run"
    metrics = run(_offset_pipeline(), _recording(), {}, out, dataset="line", report=True)
    for name in (
        "estimate.tum",
        "estimate.npz",
        "groundtruth.tum",
        "metrics.json",
        "report.html",
        "trajectory.png",
    ):
        assert (out / name).is_file(), name
    assert metrics["ate_rmse_m"] == pytest.approx(0.3, abs=1e-9)
    assert metrics["ate_max_m"] == pytest.approx(0.3, abs=1e-9)
    assert metrics["heading_rmse_rad"] == pytest.approx(0.0, abs=1e-9)
    assert metrics["nees_mean"] == pytest.approx(0.3**2 / 0.01, rel=1e-6)  # e^T P^-1 e with e = (0.3, 0, 0)
    assert json.loads((out / "metrics.json").read_text())["settings"] == {"dx": 0.3}
    npz = np.load(out / "estimate.npz")
    assert npz["mean"].shape == (51, 3) and npz["cov"].shape == (51, 3, 3)
    assert list(npz["state_labels"]) == ["x", "y", "theta"]


def test_eval_cli_agrees_with_metrics(tmp_path, capsys):
    out = tmp_path / "run"
    metrics = run(_offset_pipeline(), _recording(), {"dx": 0.2}, out, dataset="line", report=False)
    code = main(
        ["eval", "ape", "--ref", str(out / "groundtruth.tum"), "--est", str(out / "estimate.tum"), "--json"]
    )
    assert code == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["rmse"] == pytest.approx(metrics["ate_rmse_m"], abs=1e-6)


def test_existing_folder_refused_then_replaced_only_on_success(tmp_path):
    out = tmp_path / "run"
    run(_offset_pipeline(), _recording(), {}, out, dataset="line", report=False)
    before = (out / "metrics.json").read_text()
    with pytest.raises(SettingsError, match="--force"):
        run(_offset_pipeline(), _recording(), {}, out, dataset="line", report=False)
    with pytest.raises(SettingsError, match="deliberate"):
        run(_offset_pipeline(fail=True), _recording(), {}, out, dataset="line", force=True, report=False)
    assert (out / "metrics.json").read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary folders left behind
    run(_offset_pipeline(), _recording(), {"dx": 0.1}, out, dataset="line", force=True, report=False)
    assert json.loads((out / "metrics.json").read_text())["settings"]["dx"] == 0.1


def test_unknown_setting_lists_valid_ones():
    with pytest.raises(SettingsError, match="valid: dx"):
        _offset_pipeline().resolve({"dy": 1})


@pytest.mark.parametrize(
    "text, expected",
    [
        ("a=1", ("a", 1)),
        ("a=0.5", ("a", 0.5)),
        ("a=true", ("a", True)),
        ("a=[1,2,3]", ("a", [1, 2, 3])),
        ("init=truth", ("init", "truth")),
    ],
)
def test_set_values_parse_as_json_else_string(text, expected):
    assert parse_assignment(text) == expected


def test_user_mistakes_exit_2_with_one_line(tmp_path, capsys):
    missing = tmp_path / "nope.tum"
    assert main(["eval", "ape", "--ref", str(missing), "--est", str(missing)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("locmap: error:") and "\n" not in err
    bad = tmp_path / "bad.tum"
    bad.write_text("0 1 2 3 0 0 0 1\n1 2 x 4 0 0 0 1\n")
    assert main(["eval", "ape", "--ref", str(bad), "--est", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.tum:2" in err and "\n" not in err
    assert main(["run", "no-such-pipeline", "--dataset", "x"]) == 2


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert "locmap" in capsys.readouterr().out


def test_nees_skips_epochs_without_a_positive_definite_covariance():
    from locmap.pipelines.runner import score_result

    rec = _recording()
    t = rec.groundtruth.t[:3]
    mean = rec.groundtruth.planar[:3] + np.array([0.1, 0.0, 0.0])
    cov = np.stack([np.zeros((3, 3)), np.eye(3) * 0.01, np.eye(3) * 0.04])
    scores = score_result(Result(t, mean, cov), rec.groundtruth)
    metrics, series = scores.metrics, scores.series
    assert np.isnan(series["nees"][0])
    assert metrics["nees_mean"] == pytest.approx((1.0 + 0.25) / 2)  # 0.1^2/0.01 and 0.1^2/0.04


def test_joint_pipeline_gets_all_recordings_and_writes_one_folder_each(tmp_path):
    recs = [replace(_recording(), metadata={"robot": k}) for k in (1, 2)]
    single = _offset_pipeline()

    def joint_run(recordings, settings, rng, progress):
        return [single.run(r, {"dx": 0.1 * r.metadata["robot"]}, rng, progress) for r in recordings]

    joint = Pipeline("joint", "all robots at once", (), joint_run, joint=True)
    metrics = run(joint, recs, {}, tmp_path / "out", dataset="line", report=False)
    assert metrics["robots"]["robot1"]["ate_rmse_m"] == pytest.approx(0.1)
    assert metrics["robots"]["robot2"]["ate_rmse_m"] == pytest.approx(0.2)
    assert metrics["mean"]["ate_rmse_m"] == pytest.approx(0.15)
    with pytest.raises(SettingsError, match="--robot all"):
        run(joint, recs[0], {}, tmp_path / "other", dataset="line")


def test_convert_writes_every_robot_or_the_one_asked_for(data, tmp_path, capsys):
    from locmap.data.datasets import load_recording

    assert main(["datasets", "convert", "mrclam7", str(tmp_path / "all"), "--data-dir", str(data)]) == 0
    robots = load_recording(tmp_path / "all")
    assert [r.metadata["robot"] for r in robots] == [1, 2, 3, 4, 5]
    original = load_recording("mrclam7", robot=4, data_dir=data)
    np.testing.assert_array_equal(robots[3]["landmarks"]["range"], original["landmarks"]["range"])
    assert (
        main(
            ["datasets", "convert", "mrclam7", str(tmp_path / "r2"), "--robot", "2", "--data-dir", str(data)]
        )
        == 0
    )
    np.testing.assert_array_equal(load_recording(tmp_path / "r2")["velocity"].t, robots[1]["velocity"].t)
    assert main(["datasets", "convert", "mrclam7", str(tmp_path / "all"), "--data-dir", str(data)]) == 2
    assert "exists" in capsys.readouterr().err
