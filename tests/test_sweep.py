"""locmap sweep: tasks on a Dask LocalCluster give the numbers of the same runs made one by one, resume, and
check every swept value before running anything."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

from locmap.cli import main
from locmap.data.sim import demo_scenario
from locmap.errors import SettingsError
from locmap.pipelines import sweep
from locmap.pipelines.registry import get
from locmap.pipelines.runner import run

FIXED = {"calibrate": False, "range_std": 0.1, "bearing_std": 0.035}
TIMING = ("runtime_s", "realtime_factor")


def _numbers(metrics: dict) -> dict:
    return {k: v for k, v in sweep.row_numbers(metrics).items() if k not in TIMING}


def _sim_sweep(out, grid=None, seeds=(0, 1), settings=FIXED):
    p = get("ekf-localization")
    tasks = sweep.plan(p, ["sim"], {"sim": [None]}, list(seeds), grid or {"gate": [0.99, 0.9]}, settings)
    job = sweep.Job(p.name, settings, str(out), duration=15.0)
    return job, tasks, sweep.sweep(job, tasks, workers=1, processes=False)


@pytest.fixture(scope="module")
def sim_sweep(tmp_path_factory):
    return _sim_sweep(tmp_path_factory.mktemp("sweep") / "out")


def test_sweep_equals_single_runs(sim_sweep, tmp_path):
    job, tasks, rows = sim_sweep
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    for task, r in zip(tasks, rows, strict=True):
        rec = demo_scenario(seed=sweep.data_seed(task.seed), duration=15.0)
        single = run(
            get("ekf-localization"),
            rec,
            {**FIXED, **task.swept},
            tmp_path / task.folder,
            dataset="sim",
            seed=task.seed,
            report=False,
        )
        assert r["gate"] == task.swept["gate"] and r["seed"] == task.seed
        got = {k: v for k, v in r.items() if k in _numbers(single)}
        assert got == _numbers(single)
    # the simulated data change with the seed, so do the errors
    assert rows[0]["ate_rmse_m"] != rows[1]["ate_rmse_m"]
    assert not any(r["draws_random"] for r in rows)


def test_sweep_table_and_figure(sim_sweep):
    job, tasks, rows = sim_sweep
    out = Path(job.out)
    with open(out / "sweep.csv") as f:
        table = list(csv.DictReader(f))
    assert [int(t["seed"]) for t in table] == [t.seed for t in tasks]
    assert [float(t["ate_rmse_m"]) for t in table] == [r["ate_rmse_m"] for r in rows]
    assert (out / "sweep.png").stat().st_size > 1000


def test_sweep_resumes(sim_sweep):
    job, tasks, rows = sim_sweep
    out = Path(job.out)
    stamps = {t.folder: (out / t.folder / "metrics.json").stat().st_mtime_ns for t in tasks}
    shutil.rmtree(out / tasks[0].folder)  # a run not made yet (runs appear whole or not at all)
    again = sweep.sweep(job, tasks, workers=1, processes=False)
    assert [r["ate_rmse_m"] for r in again] == [r["ate_rmse_m"] for r in rows]
    now = {t.folder: (out / t.folder / "metrics.json").stat().st_mtime_ns for t in tasks}
    assert [now[t.folder] == stamps[t.folder] for t in tasks] == [False, True, True, True]
    other = sweep.Job(job.pipeline, {**job.settings, "lag": 0.0}, job.out, duration=job.duration)
    with pytest.raises(SettingsError, match="holds a sweep of"):
        sweep.sweep(other, tasks, workers=1, processes=False)


def test_sweep_flags_random_draws(tmp_path):
    _, _, rows = _sim_sweep(tmp_path, {"outliers": [0.2]}, seeds=(3,))
    assert rows[0]["draws_random"] is True


def test_failed_run_is_a_row(tmp_path, capsys):
    """A run whose data do not suit its settings (no first fix from 30 landmarks) fails alone: its row says
    why, the others finish, the command exits 3."""
    out = tmp_path / "sw"
    argv = [
        "sweep",
        "ekf-localization",
        "--dataset",
        "sim",
        "--duration",
        "10",
        "--grid",
        "init_landmarks=[2,30]",
    ]
    assert main([*argv, "--out", str(out), "--threads", "--workers", "1"]) == 3
    with open(out / "sweep.csv") as f:
        table = list(csv.DictReader(f))
    assert [r["status"] for r in table] == ["ok", "failed"]
    assert "30 landmarks" in table[1]["error"] and "failed: sim robot None seed 0" in capsys.readouterr().out


def test_every_value_checked_before_running(tmp_path):
    p = get("ekf-localization")
    with pytest.raises(SettingsError, match="setting gate: got 1.5"):
        sweep.plan(p, ["sim"], {"sim": [None]}, [0], {"gate": [0.99, 1.5]}, {})
    with pytest.raises(SettingsError, match="unknown setting"):
        sweep.plan(p, ["sim"], {"sim": [None]}, [0], {"gait": [0.99]}, {})
    with pytest.raises(SettingsError, match="both by --grid and --set"):
        sweep.plan(p, ["sim"], {"sim": [None]}, [0], {"gate": [0.99]}, {"gate": 0.9})
    out = tmp_path / "never"
    code = main(["sweep", "ekf-localization", "--dataset", "sim", "--grid", "gate=[2]", "--out", str(out)])
    assert code == 2 and not out.exists()


def test_grid_and_seeds_parsing():
    assert sweep.parse_grid(["alpha=[[1,2,3,4],[0,0,0,0]]", "gate=[0.9]"]) == {
        "alpha": [[1, 2, 3, 4], [0, 0, 0, 0]],
        "gate": [0.9],
    }
    assert sweep.parse_seeds("0-3") == [0, 1, 2, 3] and sweep.parse_seeds("5,2") == [5, 2]
    for bad in ("gate=0.9", "gate=[]", "gate"):
        with pytest.raises(SettingsError, match="--grid"):
            sweep.parse_grid([bad])
    for bad in ("a-b", "3-1", "-1", ""):
        with pytest.raises(SettingsError, match="--seeds"):
            sweep.parse_seeds(bad)


def test_sample_draws_combinations():
    p = get("ekf-localization")
    grid = {"gate": [0.9, 0.95, 0.99], "lag": [0.0, 0.1, 0.2]}
    tasks = sweep.plan(p, ["sim"], {"sim": [None]}, [0], grid, {}, sample=4, sample_seed=1)
    combos = [tuple(t.swept.values()) for t in tasks]
    assert len(set(combos)) == 4 and all(c[0] in grid["gate"] and c[1] in grid["lag"] for c in combos)


def test_real_data_sweep_equals_cli_runs(data, tmp_path):
    """MR.CLAM 7, robots 1 and 2, two seeds, 20 s from the true start pose: each row is the metrics.json of
    ``locmap run`` with that robot, seed and gate; the EKF draws nothing, so both seeds agree and say so."""
    out = tmp_path / "sw"
    args = ["--dataset", "mrclam7", "--data-dir", str(data), "--duration", "20", "--set", "init=truth"]
    code = main(
        ["sweep", "ekf-localization", *args, "--robot", "1,2", "--seeds", "0-1"]
        + ["--grid", "gate=[0.99]", "--out", str(out), "--threads", "--workers", "2"]
    )
    assert code == 0
    with open(out / "sweep.csv") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 4
    for r in table:
        single = tmp_path / f"single-{r['robot']}-{r['seed']}"
        argv = ["run", "ekf-localization", *args, "--robot", r["robot"], "--seed", r["seed"]]
        assert main([*argv, "--set", "gate=0.99", "--out", str(single), "--no-report"]) == 0
        metrics = json.loads((single / "metrics.json").read_text())
        expected = {k: str(v) for k, v in _numbers(metrics).items()}
        assert {k: r[k] for k in expected} == expected
        assert r["draws_random"] == "False"
    by_seed = {s: [r["ate_rmse_m"] for r in table if r["seed"] == s] for s in ("0", "1")}
    assert by_seed["0"] == by_seed["1"]
