"""`locmap demo` writes a self-contained report and metrics; its filters track the simulated truth."""

from __future__ import annotations

import json
import re

import pytest

from locmap.cli import main


def test_demo_writes_report_and_metrics(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--seed", "1"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    html = (out / "report.html").read_text()
    assert "<img" in html and not re.search(r'src="(?!data:image/png;base64,)', html)  # every figure inlined
    for section in ("EKF and particle-filter", "UMBmark", "sonar", "Linear Gauss-Markov"):
        assert section in html
    # the simulated range-bearing sensor has 0.1 m noise: a working filter stays well inside that
    assert metrics["robot"]["ekf"]["ate_rmse_m"] < 0.1
    assert metrics["robot"]["pf"]["ate_rmse_m"] < 0.15
    assert "report.html" in capsys.readouterr().out
    # the EKF's estimate and the truth at its epochs reproduce its ATE through locmap eval
    capsys.readouterr()
    assert main(["eval", "ape", str(out / "groundtruth.tum"), str(out / "estimate.tum"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rmse"] == pytest.approx(metrics["robot"]["ekf"]["ate_rmse_m"])
