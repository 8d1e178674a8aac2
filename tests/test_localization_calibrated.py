"""The calibrated localizer: its in-place EKF against the generic EKF on the same models, the models'
Jacobians, the held-command integrals and epochs, and the online range calibration on MR.CLAM."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import platform_settings
from locmap.data.datasets import load_recording
from locmap.estimation import ekf
from locmap.estimation.gaussian import Gaussian
from locmap.estimation.jacobians import check_jacobians
from locmap.localization.calibration import (
    N_FIXED,
    AugmentedStep,
    CalibratedReading,
    CommandCalibration,
    SensorCalibration,
)
from locmap.localization.ekf import CalibratedLocalizer
from locmap.models.motion import Unicycle
from locmap.pipelines import ekf_localization
from locmap.pipelines.ekf_localization import _epochs, _held_increments

LANDMARKS = np.array([[3.0, 1.0], [0.0, 5.0], [4.0, 4.0]])
ALPHA = (0.01, 0.001, 0.001, 0.0001)


def _state(rng):
    x = np.concatenate(
        [[0.5, -0.3, 0.4, 0.95, 0.85, 0.02, 1.1, 0.6, 1.01, -0.4, 0.02, 0.01, 0.03], [0.05, -0.1, 0.0]]
    )
    A = rng.normal(size=(x.size, x.size)) * 0.05
    return x, A @ A.T + 1e-3 * np.eye(x.size)


def _localizer(x, P, **kw):
    return CalibratedLocalizer(
        Gaussian(x, P),
        [7, 8, 9],
        LANDMARKS,
        np.diag([0.07, 0.02]) ** 2,
        CommandCalibration(),
        SensorCalibration(common_std=0.1),
        ALPHA,
        gate=None,
        **kw,
    )


@pytest.mark.parametrize("u", [(0.02, 0.01), (0.0, -0.03), (0.0, 0.0)])  # moving, turning in place, still
def test_in_place_ekf_step_equals_the_generic_ekf_on_the_same_models(u):
    rng = np.random.default_rng(1)
    x, P = _state(rng)
    dt = 0.1
    filt = _localizer(x, P)
    filt.predict(u[0], u[1], dt)
    step = AugmentedStep(CommandCalibration(), SensorCalibration(common_std=0.1), dt)
    U = Unicycle().input_noise(np.array(u), ALPHA)
    ref = ekf.predict(Gaussian(x, P), step, np.array(u), U, step.Q(x.size))
    assert filt.x == pytest.approx(ref.mean, abs=1e-12)
    assert filt.P == pytest.approx(ref.cov, abs=1e-12)
    z = CalibratedReading(LANDMARKS[1], 1).h(ref.mean) + np.array([0.05, -0.02])
    assert filt.observe(8, z) is True
    ref, _ = ekf.update(ref, z, CalibratedReading(LANDMARKS[1], 1), np.diag([0.07, 0.02]) ** 2)
    assert filt.x == pytest.approx(ref.mean, abs=1e-12)
    assert filt.P == pytest.approx(ref.cov, abs=1e-10)
    assert filt.observe(99, z) is None and filt.counters["unknown_id"] == 1


def test_iterated_update_converges_to_the_map_estimate_of_one_reading():
    # the IEKF fixed point minimises (x - m)^T P^-1 (x - m) + (z - h(x))^T R^-1 (z - h(x)): its gradient is 0
    rng = np.random.default_rng(2)
    x, P = _state(rng)
    P[:3, :3] += np.diag([0.3, 0.3, 0.2])
    R = np.diag([0.07, 0.02]) ** 2
    model = CalibratedReading(LANDMARKS[0], 0)
    z = model.h(x) + np.array([0.4, 0.3])
    filt = _localizer(x, P, iterations=30)
    filt.observe(7, z)
    xi = filt.x
    H = model.jacobian(xi)
    grad = np.linalg.solve(P, xi - x) - H.T @ np.linalg.solve(R, model.residual(z, model.h(xi)))
    assert np.max(np.abs(grad)) < 1e-6 * np.max(np.abs(np.linalg.solve(P, xi - x)))


def test_models_of_the_whole_state_have_the_right_jacobians():
    rng = np.random.default_rng(3)
    x, _ = _state(rng)
    step = AugmentedStep(CommandCalibration(), SensorCalibration(), 0.1)
    for u in ([0.02, 0.01], [0.0, -0.03], [0.015, -0.05]):
        assert check_jacobians(step, x, np.array(u)).passed
    for row in range(3):
        assert check_jacobians(CalibratedReading(LANDMARKS[row], row), x).passed


def test_held_increments_and_epochs_by_hand():
    tc = np.array([0.0, 1.0, 2.0])
    ds, dth = _held_increments(
        tc + 0.2, np.array([1.0, 2.0, 0.5]), np.array([0.1, -0.1, 0.0]), np.array([0.0, 1.0, 1.5, 3.0])
    )
    # commands act from 0.2, 1.2, 2.2 s and are held
    assert ds == pytest.approx([0.8, 0.2 * 1 + 0.3 * 2, 0.7 * 2 + 0.8 * 0.5])
    assert dth == pytest.approx([0.08, 0.02 - 0.03, -0.07])
    times, event = _epochs(0.0, 0.45, np.array([0.0, 0.25, 0.3]), 0.1)
    # gaps of 0.25, 0.05 and 0.15 s cut into 3, 1 and 2 equal pieces of at most 0.1 s
    assert times == pytest.approx([0.0, 0.25 / 3, 0.5 / 3, 0.25, 0.3, 0.375, 0.45])
    assert event.tolist() == [-1, -1, -1, 1, 2, -1, -1]


def test_the_range_distortion_is_learned_online_as_the_truth_shows(data):
    # the filter never sees the truth; the test regresses the excerpt's relative range error on bearing^2
    rec = load_recording("mrclam7", robot=1, data_dir=data)
    ex = rec.between(rec.span[0] + 100.0, rec.span[0] + 220.0)
    pipeline = ekf_localization.PIPELINE
    res = pipeline.run(ex, platform_settings(pipeline, {}), np.random.default_rng(0), lambda it, **k: it)
    s = ex["landmarks"]
    lm = {int(i): k for k, i in enumerate(ex.landmarks.ids.tolist())}
    known = np.array([int(i) in lm for i in s["id"].tolist()])
    t = s.t[known]
    inside = (t > ex.groundtruth.t[0]) & (t < ex.groundtruth.t[-1])
    pose = ex.groundtruth.interpolate(t[inside]).planar
    xy = ex.landmarks.xy[[lm[int(i)] for i in s["id"][known][inside]], :2]
    r_true = np.hypot(*(xy - pose[:, :2]).T)
    b = s["bearing"][known][inside]
    rel = s["range"][known][inside] / r_true - 1.0
    ok = np.abs(rel) < 0.3
    (_, d_true), *_ = np.linalg.lstsq(np.column_stack([np.ones(ok.sum()), b[ok] ** 2]), rel[ok], rcond=None)
    assert d_true < -0.3  # a real effect: ranges short at the edge of the field of view
    assert res.extra_metrics["final_d_r"] == pytest.approx(d_true, abs=0.15)


def test_bad_localizer_arguments_are_refused():
    x, P = _state(np.random.default_rng(4))
    with pytest.raises(Exception, match="belief"):
        _localizer(x[:-1], P[:-1, :-1])
    with pytest.raises(Exception, match="iterations"):
        _localizer(x, P, iterations=0)
    assert N_FIXED == 13
