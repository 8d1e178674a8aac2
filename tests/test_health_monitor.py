"""Health monitor: the NIS of a reading against a pose belief, the windowed test and the gated run, the
faults injected, the scorer's flagged divergences and recovery times, and the wiring in the filters."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from locmap.data.sim import demo_scenario
from locmap.evaluation.scoring import health_scores
from locmap.geometry import se2
from locmap.localization.health import HealthMonitor, pose_nis
from locmap.pipelines import estimate
from locmap.pipelines.monitoring import displaced, inject_faults
from locmap.pipelines.readings import flat_readings
from locmap.pipelines.runner import score_result


def test_pose_nis_is_chi_square_for_a_consistent_belief():
    rng = np.random.default_rng(0)
    mean, cov = np.array([1.0, 2.0, 0.3]), np.diag([0.02, 0.03, 0.01]) ** 2
    R = np.diag([0.05, 0.02]) ** 2
    lm = np.array([4.0, 5.0])
    nis = []
    for _ in range(1500):
        x = rng.multivariate_normal(mean, cov)
        d = lm - x[:2]
        z = np.array([np.hypot(*d), np.arctan2(d[1], d[0]) - x[2]]) + rng.multivariate_normal(np.zeros(2), R)
        nis.append(pose_nis(mean, cov, lm, z, R))
    # mean of 1500 chi-square(2): 2 +- 0.052 (1 sigma); linearization error is far below that here
    assert np.mean(nis) == pytest.approx(2.0, abs=0.2)
    assert np.mean(np.array(nis) > chi2.ppf(0.99, 2)) == pytest.approx(0.01, abs=0.01)


def test_monitor_stays_quiet_on_chi_square_and_flags_inflated_or_gated_readings():
    rng = np.random.default_rng(1)
    t = np.arange(4000) * 0.25  # 4 readings a second
    quiet = HealthMonitor(window=5.0, p_alarm=0.999, gated_run=5)
    for ti, v in zip(t, rng.chisquare(2, len(t)), strict=True):
        quiet.observe(ti, v)
    assert len(quiet.alarms) <= 3  # 1000 s of consistent readings: at most a few false alarms
    loud = HealthMonitor(window=5.0, p_alarm=0.999, gated_run=0)
    values = rng.chisquare(2, len(t)) * np.where(t >= 500.0, 4.0, 1.0)  # NIS 4x too large from 500 s
    for ti, v in zip(t, values, strict=True):
        loud.observe(ti, v)
    first = [a for a, _ in loud.alarms if a >= 500.0][0]
    assert first - 500.0 <= 5.0  # within one window
    run = HealthMonitor(window=5.0, p_alarm=None, gated_run=5)
    flags = [run.observe(i * 0.25, 50.0 if i >= 10 else 1.0) for i in range(20)]
    assert flags.index(True) == 14  # the fifth reading outside the gate in a row
    run.relocalized(4.0)
    assert not run.alarming and run.intervals(9.0) == [[3.5, 4.0]]


def test_health_scores_against_hand_made_errors():
    t = np.arange(0.0, 300.0, 0.5)
    dist = np.full(t.shape, 0.05)
    dist[(t >= 100) & (t < 130)] = 2.0  # a divergence of 30 s
    dist[(t >= 200) & (t < 205)] = 3.0  # 5 s above 1 m: not a divergence
    dist[(t >= 205) & (t < 212)] = 0.5
    faults = [["kidnap", 200.0, 200.0], ["blackout", 90.0, 95.0]]
    out = health_scores(t, dist, [[104.0, 110.0]], faults)
    assert out["divergences"] == 1 and out["divergences_flagged"] == 1
    assert out["intervals"][0]["t0"] == 100.0 and out["intervals"][0]["flag_delay_s"] == 4.0
    kidnap, blackout = out["faults"]
    assert kidnap["recovery_s"] == 12.0 and kidnap["max_error_m"] == 3.0
    assert blackout["recovery_s"] == 35.0  # the divergence from 100 s to 130 s comes first
    late = health_scores(t, dist, [[111.0, 120.0]], faults)
    assert late["divergences_flagged"] == 0 and late["intervals"][0]["flag_delay_s"] is None
    before = health_scores(t, dist, [[95.0, 101.0]], faults)  # on at the start: flagged at once
    assert before["intervals"][0]["flag_delay_s"] == 0.0


def test_faults_injected_as_set_and_seeded():
    rec = demo_scenario(seed=0, duration=60.0)
    t0 = rec.span[0]
    s = {"blackout": [10.0, 30.0], "wrong_ids": [45.0, 5.0], "kidnap_at": 20.0, "kidnap_shift": [1.0, 90.0]}
    out, faults = inject_faults(rec, s, np.random.default_rng(3))
    (t, old, z), (t_new, new, z_new) = flat_readings(rec["landmarks"]), flat_readings(out["landmarks"])
    dark = (t >= t0 + 10) & (t < t0 + 40)
    assert len(t_new) == len(t) - dark.sum() and not np.any((t_new >= t0 + 10) & (t_new < t0 + 40))
    np.testing.assert_array_equal(z_new, z[~dark])
    burst = (t_new >= t0 + 45) & (t_new < t0 + 50)
    assert burst.sum() > 20 and np.all(new[burst] != old[~dark][burst])
    assert np.all(np.isin(new[burst], rec.landmarks.ids))
    np.testing.assert_array_equal(new[~burst], old[~dark][~burst])
    assert [e[0] for e in faults.events] == ["wrong_ids", "blackout", "kidnap"]
    assert np.hypot(*faults.kidnap_pose[:2]) == pytest.approx(1.0)
    assert abs(faults.kidnap_pose[2]) == pytest.approx(np.pi / 2)
    again = inject_faults(rec, s, np.random.default_rng(3))[1]
    np.testing.assert_array_equal(again.kidnap_pose, faults.kidnap_pose)
    pose = np.array([[1.0, -2.0, 2.5], [0.0, 0.0, -3.0]])
    np.testing.assert_allclose(displaced(pose, faults.kidnap_pose), se2.compose(pose, faults.kidnap_pose))


@pytest.mark.parametrize(
    "name, settings",
    [
        ("ekf-localization", {"calibrate": False}),
        ("ukf-localization", {"calibrate": False}),
        ("pf-localization", {"calibrate": False, "calibrate_range": False, "particles": 100}),
    ],
)
def test_a_kidnapped_filter_is_flagged_relocalized_and_recovers(name, settings):
    rec = demo_scenario(seed=0, duration=45.0)
    r = estimate(name, rec, seed=1, kidnap_at=20.0, **KNOWN, **settings)
    m = _kidnap_handled(rec, r, 20.0)
    scored = score_result(r, rec.groundtruth).metrics["health"]
    assert scored["faults"][0]["recovery_s"] < 15.0 and scored["faults"][0]["max_error_m"] < 1.5
    quiet = estimate(name, rec, seed=1, **KNOWN, **settings).extra_metrics
    assert quiet["health_alarms"] == 0 and quiet["relocalizations"] == 0
    assert m["health_alarms"] >= 1


def test_a_kidnapped_grid_is_flagged_and_relocalized():
    rec = demo_scenario(seed=0, duration=25.0)
    coarse = {"resolution": 0.5, "headings": 12, "margin": 0.0}
    r = estimate("grid-localization", rec, seed=1, kidnap_at=15.0, **KNOWN, **coarse)
    _kidnap_handled(rec, r, 15.0)


KNOWN = {"range_std": 0.1, "bearing_std": 0.035, "range_error_std": 0.0, "range_common_std": 0.0}


def _kidnap_handled(rec, r, at: float) -> dict:
    """The Result's metrics, after checking that the kidnapping at ``at`` s was recorded, flagged within
    2 s and relocalized within 5 s."""
    t0, m = rec.span[0], r.extra_metrics
    assert m["faults"] == [{"fault": "kidnap", "t0": t0 + at, "t1": t0 + at}]
    alarms = np.array(m["health_alarm_times"]) - t0
    assert np.any((alarms >= at) & (alarms <= at + 2.0))
    fixes = np.array(m["relocalization_times"]) - t0
    assert np.any((fixes >= at) & (fixes <= at + 5.0))
    return m
