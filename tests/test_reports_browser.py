"""Every pipeline's report and the demo's, opened in headless Chromium: each image decodes, no script or
resource error, no horizontal overflow at 1280 px and at a phone's width; a screenshot at 1280 px is kept."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import pytest

from conftest import GRID_MAP_CASES, IN_CI
from locmap.data.datasets import load_recording
from locmap.pipelines import runner
from locmap.pipelines.demo import run_demo
from locmap.pipelines.registry import get

# pipeline, dataset, robot, excerpt start and duration [s], settings: every pipeline once, on a short excerpt
REPORTS = [
    ("dead-reckoning", "mrclam7", 1, 0.0, 30.0, {}),
    ("ekf-localization", "mrclam7", 2, 0.0, 30.0, {}),
    ("ukf-localization", "mrclam7", 2, 0.0, 20.0, {}),
    ("pf-localization", "mrclam7", 2, 0.0, 20.0, {"particles": 200}),
    ("grid-localization", "mrclam7", 2, 0.0, 15.0, {}),
    ("cooperative-localization", "mrclam7", "all", 0.0, 20.0, {"init": "truth"}),
    ("ekf-slam", "mrclam7", 1, 0.0, 30.0, {}),
    ("fastslam", "mrclam7", 1, 0.0, 20.0, {"particles": 10}),
    ("graph-slam", "mrclam7", 1, 0.0, 30.0, {}),
    ("beacon-pose", "mrclam7", 2, 0.0, 30.0, {}),
    ("triangulation", "mrclam7", 2, 0.0, 30.0, {}),
    ("range-only", "plaza1", None, 0.0, 60.0, {}),
    ("trilateration", "plaza1", None, 0.0, 120.0, {}),
    ("gnss-wls", "android2021", None, 0.0, None, {}),
    ("gnss-ins", "planetary3", None, 0.0, 40.0, {}),
    ("strapdown", "planetary3", None, 0.0, 40.0, {"duration": 20.0}),
    ("gnss-spp", "rinex0759", None, 0.0, 600.0, {}),
    ("gnss-ekf", "android2023", None, 0.0, None, {}),
    ("laser-odometry", "intel-log", None, 0.0, 40.0, {}),
    ("laser-slam", "intel-log", None, 0.0, 40.0, {}),
    ("place-recognition", "intel-log", None, 0.0, 40.0, {}),
    ("occupancy-grid", "intel-log", None, 0.0, 300.0, {"resolution": 0.1}),
    *GRID_MAP_CASES,
]

# Counts script errors, failed loads (images included) and console.error calls before the page's own content.
_WATCH = (
    "<script>window.__errors = 0; addEventListener('error', () => window.__errors++, true);"
    "const __e = console.error; console.error = (...a) => { window.__errors++; __e(...a); };</script>"
)
_PROBE = """<script>addEventListener("load", () => {
  const imgs = [...document.images];
  const d = document.createElement("div");
  d.id = "locmap-probe";
  d.dataset.images = imgs.length;
  d.dataset.broken = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).length;
  d.dataset.errors = window.__errors;
  d.dataset.overflow = document.documentElement.scrollWidth > innerWidth + 1 ? 1 : 0;
  d.dataset.width = innerWidth;
  document.body.appendChild(d);
});</script>"""


@pytest.fixture(scope="module")
def chromium():
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        if IN_CI:
            pytest.fail("chromium is required in CI (.ci/run installs Debian's chromium)")
        pytest.skip("chromium not installed")
    return path


def _open(chromium, html_path, width: int, tmp_path) -> dict:
    probed = tmp_path / f"probe-{width}-{html_path.name}"
    text = html_path.read_text(encoding="utf-8")
    probed.write_text(text.replace("<head>", "<head>" + _WATCH, 1).replace("</body>", _PROBE + "</body>"))
    args = [chromium, "--headless", "--no-sandbox", "--disable-gpu", f"--window-size={width},900"]
    env = {**os.environ, "HOME": str(tmp_path)}
    dom = subprocess.run(
        [*args, "--virtual-time-budget=10000", "--dump-dom", probed.as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    ).stdout
    found = re.search(r'<div id="locmap-probe"([^>]*)>', dom)
    assert found, f"{html_path}: the page did not finish loading in Chromium"
    probe = dict(re.findall(r'data-(\w+)="([^"]*)"', found.group(1)))
    if width == 1280:
        shot = html_path.with_name("screenshot.png")
        subprocess.run(
            [*args, f"--screenshot={shot}", probed.as_uri()], capture_output=True, timeout=120, env=env
        )
        assert shot.stat().st_size > 0
    return {k: (int(v) if isinstance(v, str) and v.isdigit() else v) for k, v in probe.items()}


def _check(chromium, html_path, tmp_path):
    for width in (1280, 400):
        probe = _open(chromium, html_path, width, tmp_path)
        assert probe["images"] > 0 and probe["broken"] == 0, (html_path, width, probe)
        assert probe["errors"] == 0, (html_path, width, probe)
        assert probe["overflow"] == 0, (html_path, width, probe)


@pytest.mark.parametrize("name, dataset, robot, start, duration, settings", REPORTS)
def test_pipeline_report_reads_in_a_browser(
    data, chromium, tmp_path, name, dataset, robot, start, duration, settings
):
    rec = load_recording(dataset, robot=None if robot == "all" else robot, data_dir=data)
    if isinstance(rec, list):
        rec = [r.excerpt(start, duration) for r in rec] if robot == "all" else rec[0].excerpt(start, duration)
    else:
        rec = rec.excerpt(start, duration)
    out = tmp_path / "run"
    runner.run(get(name), rec, settings, out, dataset=dataset, report=True)
    reports = sorted(out.glob("**/report.html"))
    assert reports
    _check(
        chromium, reports[0], tmp_path
    )  # several robots' reports share one layout: the first stands for all


def test_demo_report_reads_in_a_browser(chromium, tmp_path):
    out = tmp_path / "demo"
    run_demo(out, seed=3, duration=40.0)
    _check(chromium, out / "report.html", tmp_path)


def test_eval_plot_figures_read_in_a_browser(data, chromium, tmp_path, capsys):
    """``locmap eval ape ... --plot`` (KITTI 00, Sim(3)) and ``eval res --plot``: their HTML opens with every
    figure decoded, at both widths."""
    from locmap.cli import main

    d = data / "trajectories"
    gt, orb = str(d / "KITTI_00_gt.txt"), str(d / "KITTI_00_ORB.txt")
    plots, saved = tmp_path / "plots", tmp_path / "ape.json"
    args = [
        "eval",
        "ape",
        gt,
        orb,
        "-a",
        "-s",
        "--plot",
        "--plot-dir",
        str(plots),
        "--save-results",
        str(saved),
    ]
    assert main(args) == 0
    assert "rmse  0.937709 m" in capsys.readouterr().out
    _check(chromium, plots / "eval.html", tmp_path)
    assert main(["eval", "res", str(saved), str(saved), "--plot", "--plot-dir", str(plots)]) == 0
    _check(chromium, plots / "eval_res.html", tmp_path)


def test_every_pipeline_has_a_report_case():
    from locmap.pipelines.registry import TABLE

    assert set(TABLE) <= {case[0] for case in REPORTS}
