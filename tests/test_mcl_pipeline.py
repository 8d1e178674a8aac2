"""pf-localization with its default settings on MR.CLAM excerpts: started from the first fix, the command
and sensor calibration estimated online, against the Vicon truth and the calibration measured offline."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import platform_settings
from locmap.data.datasets import load_recording
from locmap.pipelines.pf_localization import PIPELINE
from locmap.pipelines.runner import score_result


@pytest.mark.parametrize("robot", [1, 3])
def test_default_settings_on_two_minutes_of_mrclam(data, robot):
    rec = load_recording(data / "mrclam" / "MRCLAM_Dataset7", robot=robot)
    t0 = rec.span[0]
    excerpt = rec.between(t0 + 200.0, t0 + 320.0)
    settings = platform_settings(PIPELINE, {"particles": 500})
    res = PIPELINE.run(excerpt, settings, np.random.default_rng(robot), lambda it, **k: it)
    m = score_result(res, excerpt.groundtruth).metrics
    assert m["ate_rmse_m"] < 0.2
    assert 1.0 < m["nees_mean"] < 8.0
    c = res.counters
    assert c["used"] + c["outliers"] + c["unknown_ids"] == c["measurements"] > 100
    assert c["outliers"] < 0.02 * c["measurements"]
    # evidence/localization_errors.py measures d_r = -0.44 .. -0.51 against the truth on every robot
    assert -0.8 < res.extra_metrics["final_d_r"] < -0.2


def test_convergence_times_against_a_constructed_error_history():
    """Error 1 m before 5 s, a 1 m excursion over 30-31 s, 0 elsewhere: the estimate first stays within
    0.5 m (for 10 s) at 5 s and stays there for good after 31 s."""
    from locmap.evaluation.scoring import convergence

    t = np.arange(0.0, 59.0, 0.1)
    off = (t < 5.0 - 1e-9) | ((t > 30.0 + 1e-9) & (t < 31.0 - 1e-9))
    got = convergence(t, np.where(off, 1.0, 0.0))
    assert got["localized_after_s"] == pytest.approx(5.0)
    assert got["converged_after_s"] == pytest.approx(31.0)
