"""Monte Carlo localization: likelihood, motion sampling and KLD size against closed forms; global
localization on the simulator; the pipeline on the simulator and on a MR.CLAM excerpt."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2, multivariate_normal

from locmap.data.datasets import load_recording
from locmap.data.sim import demo_scenario
from locmap.errors import InputError
from locmap.estimation.particles import ParticleSet
from locmap.localization.particle import (
    MCL,
    MCLBelief,
    kld_size,
    point_log_likelihood,
    sample_motion,
)
from locmap.models.motion import Unicycle
from locmap.models.sensors import RangeBearing
from locmap.pipelines import runner
from locmap.pipelines.odometry import walk
from locmap.pipelines.pf_localization import PIPELINE
from locmap.pipelines.runner import score_result


def test_point_log_likelihood_matches_scipy_per_particle():
    rng = np.random.default_rng(1)
    states = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi], size=(50, 3))
    lm = rng.uniform(-8, 8, size=(3, 2))
    z = np.column_stack([rng.uniform(1, 9, 3), rng.uniform(-3, 3, 3)])
    R = np.array([[0.04, 0.01], [0.01, 0.01]])
    sensor = RangeBearing()
    got = point_log_likelihood(states, sensor, lm, z, R)
    want = [
        sum(
            multivariate_normal(sensor.h(x, lm[j]), R).logpdf(
                sensor.h(x, lm[j]) + sensor.residual(z[j], sensor.h(x, lm[j]))
            )
            for j in range(3)
        )
        for x in states
    ]
    np.testing.assert_allclose(got, want, rtol=1e-10)
    # the outlier mixture: log((1 - p) N + p c) per reading
    p, c = 0.1, 0.02
    mixed = point_log_likelihood(states[:1], sensor, lm[:1], z[:1], R, p, c)
    n = math.exp(point_log_likelihood(states[:1], sensor, lm[:1], z[:1], R)[0])
    assert mixed[0] == pytest.approx(math.log((1 - p) * n + p * c))


def test_sample_motion_moments_match_linearized_covariance():
    rng = np.random.default_rng(2)
    model = Unicycle()
    x = np.array([1.0, 2.0, 0.3])
    u = np.array([0.5, 0.2])
    U = np.diag([1e-4, 4e-4])
    out = sample_motion(np.tile(x, (200000, 1)), model, u, U, rng)
    F, G = model.jacobians(x, u)
    np.testing.assert_allclose(out.mean(axis=0), model.f(x, u), atol=2e-4)
    np.testing.assert_allclose(np.cov(out.T), G @ U @ G.T, rtol=0.03, atol=1e-7)


def test_kld_size_against_chi_square_quantile():
    rng = np.random.default_rng(3)
    k = 60
    states = np.column_stack([np.arange(k) + 0.5, np.zeros(k), np.zeros(k)])
    states = np.repeat(states, 5, axis=0) + rng.uniform(-0.2, 0.2, (5 * k, 3)) * [1, 0, 0]
    n = kld_size(states, np.ones(len(states)), (1.0, 1.0, 1.0), 0.05, 0.01, 1, 10**9)
    exact = chi2.ppf(0.99, k - 1) / (2 * 0.05)
    assert n == pytest.approx(exact, rel=0.01)
    assert kld_size(states, np.ones(len(states)), (1.0, 1.0, 1.0), 0.05, 0.01, 10, 100) == 100


def test_mcl_settings_errors():
    with pytest.raises(InputError, match="extent"):
        MCL(extent=(1, 0, 0, 1))
    with pytest.raises(InputError, match="method"):
        MCL(extent=(0, 1, 0, 1), method="nope")
    with pytest.raises(InputError, match="log_likelihood"):
        m = MCL(extent=(0, 1, 0, 1))
        m.update(m.uniform(10, np.random.default_rng(0)), np.zeros(3))


def _run(rec, mcl: MCL, belief: MCLBelief, rng, kidnap_at=None, shift=(0.0, 0.0)):
    """A bare MCL loop over a simulated recording; optionally teleport the belief at ``kidnap_at``."""
    model, sensor = Unicycle(), RangeBearing()
    R = np.diag([0.1, 0.02]) ** 2
    lm = rec.landmarks
    stream = rec["landmarks"]
    ts, errs, nees = [], [], []
    for step in walk(rec, "velocity", ("landmarks",)):
        if step.u is not None:
            u = step.u * step.dt
            belief = mcl.predict(belief, model, u, model.input_noise(u, (0.01, 0.002, 0.002, 0.0005)), rng)
            continue
        if kidnap_at is not None and step.t >= kidnap_at:
            states = belief.particles.states + [shift[0], shift[1], 0.0]
            belief = replace(belief, particles=ParticleSet(states, belief.particles.log_weights))
            kidnap_at = None
        row = stream.row(step.index)
        if len(row["id"]) == 0:
            continue
        rows = lm.index(row["id"])
        z = np.column_stack([row["range"], row["bearing"]])
        ll = point_log_likelihood(belief.particles.states, sensor, lm.xy[rows], z, R, 0.05, 1 / (8 * np.pi))
        belief, _ = mcl.update(belief, ll, len(rows))
        belief, _ = mcl.resample(belief, rng)
        truth = rec.groundtruth.interpolate(np.array([step.t])).planar[0]
        e = belief.mean() - truth
        e[2] = (e[2] + np.pi) % (2 * np.pi) - np.pi
        ts.append(step.t)
        errs.append(np.hypot(e[0], e[1]))
        nees.append(e @ np.linalg.solve(belief.cov(), e))
    return np.array(ts), np.array(errs), np.array(nees)


def test_global_localization_converges():
    rec = demo_scenario(seed=4, duration=60.0)
    rng = np.random.default_rng(4)
    mcl = MCL(extent=rec.metadata["world"]["extent"], kld=True, n_min=1000, n_max=10000)
    t, err, nees = _run(rec, mcl, mcl.uniform(10000, rng), rng)
    late = t > 30.0
    assert np.sqrt(np.mean(err[late] ** 2)) < 0.15
    assert np.all(np.isfinite(nees[late])) and np.min(nees[late]) >= 0.0


def test_pipeline_on_a_minute_of_mrclam(data, tmp_path):
    rec = load_recording(data / "mrclam" / "MRCLAM_Dataset7", robot=2)
    t0 = rec.span[0]
    excerpt = rec.between(t0 + 100.0, t0 + 160.0)
    metrics = runner.run(
        PIPELINE,
        excerpt,
        {"init": "truth", "particles": 500},
        tmp_path / "run",
        dataset="mrclam7",
        report=False,
    )
    assert metrics["ate_rmse_m"] < 0.3
    assert metrics["heading_rmse_rad"] < 0.15
    assert 0.5 < metrics["nees_mean"] < 10.0
    assert metrics["counters"]["updates"] > 100
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert saved["settings"]["particles"] == 500
    npz = np.load(tmp_path / "run" / "estimate.npz")
    assert npz["cov"].shape == (len(npz["t"]), 3, 3)
    assert np.all(np.diff(npz["t"]) >= 0) and np.max(np.diff(npz["t"])) <= 0.5


def test_pipeline_runs_on_the_demo_recording():
    rec = demo_scenario(seed=0, duration=40.0)
    # the simulated robot acts on its commands at once, and its sensor's white noise is the recording's R
    sim = {"init": "truth", "lag": 0.0, "range_std": 0.1, "bearing_std": math.radians(2.0)}
    res = PIPELINE.run(rec, PIPELINE.resolve(sim), np.random.default_rng(0), lambda it, **k: it)
    m = score_result(res, rec.groundtruth).metrics
    assert res.mean.shape[1] == 3 and res.cov.shape[1:] == (3, 3)
    assert m["ate_rmse_m"] < 0.1
    assert 0.3 < m["nees_mean"] < 6.0


def test_kidnapped_robot_recovers_only_with_injection():
    rec = demo_scenario(seed=5, duration=70.0)
    x0 = rec.groundtruth.planar[0]
    errs = {}
    for alpha_fast in (0.0, 0.2):
        rng = np.random.default_rng(5)
        mcl = MCL(
            extent=rec.metadata["world"]["extent"], alpha_slow=0.01, alpha_fast=alpha_fast, inject_ratio=0.5
        )
        start = MCLBelief(ParticleSet.uniform(x0 + rng.normal(0, 0.05, (2000, 3))))
        t, err, _ = _run(rec, mcl, start, rng, kidnap_at=15.0, shift=(4.0, -3.0))
        errs[alpha_fast] = err[t > 65.0]
    assert np.median(errs[0.0]) > 1.0  # without injection the filter stays lost
    assert np.sqrt(np.mean(errs[0.2] ** 2)) < 0.3


def test_point_log_likelihood_fast_path_with_offset_and_wrapping_bearings():
    rng = np.random.default_rng(7)
    states = rng.uniform([-5, -5, -np.pi], [5, 5, np.pi], size=(64, 3))
    lm = rng.uniform(-8, 8, size=(4, 2))
    z = np.column_stack([rng.uniform(1, 9, 4), [3.1, -3.1, 0.2, -1.0]])
    sensor = RangeBearing(offset=np.array([0.1, -0.05, 0.2]))
    R = np.diag([0.2, 0.03]) ** 2
    got = point_log_likelihood(states, sensor, lm, z, R)
    want = [
        sum(
            multivariate_normal(np.zeros(2), R).logpdf(sensor.residual(z[j], sensor.h(x, lm[j])))
            for j in range(4)
        )
        for x in states
    ]
    np.testing.assert_allclose(got, want, rtol=1e-10)
