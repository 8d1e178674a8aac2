"""Self-calibration of the range model (scale, offset, heading offset) on simulated epochs."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import GeometryError, InputError
from locmap.positioning.calibration import calibrate_ranges

BEACONS = np.array([[-20.0, -15.0], [25.0, -10.0], [5.0, 30.0], [-15.0, 20.0]])


def _simulate(rng, K=150, scale=1.06, offset=0.25, phi=0.7, sigma=0.3):
    """K epochs: positions, headings (odometry frame), earlier poses (body frame) and ranges taken there."""
    p = rng.uniform(-10, 10, (K, 2))
    h = rng.uniform(-np.pi, np.pi, K)
    d = np.concatenate([rng.normal(0, 1.5, (K, 4, 2)), rng.normal(0, 0.1, (K, 4, 1))], axis=-1)
    d[:, -1] = 0.0  # the newest range is taken now
    ang = (h + phi)[:, None]
    shift = np.stack(
        [
            np.cos(ang) * d[..., 0] - np.sin(ang) * d[..., 1],
            np.sin(ang) * d[..., 0] + np.cos(ang) * d[..., 1],
        ],
        axis=-1,
    )
    where = p[:, None] + shift
    b = np.broadcast_to(BEACONS, (K, 4, 2)).copy()
    z = scale * np.linalg.norm(where - b, axis=-1) + offset + rng.normal(0, sigma, (K, 4))
    return p, h, d, b, z


def test_noise_free_recovers_parameters_and_positions():
    rng = np.random.default_rng(0)
    p, h, d, b, z = _simulate(rng, sigma=0.0)
    start = p + rng.normal(0, 1.0, p.shape)
    cal = calibrate_ranges(
        b,
        z,
        np.full(z.shape, 0.3),
        start,
        earlier=d,
        headings=h,
        estimate=("scale", "offset", "heading"),
        heading0=0.5,
        robust=False,
    )
    assert cal.converged
    np.testing.assert_allclose([cal.scale, cal.offset, cal.heading], [1.06, 0.25, 0.7], atol=1e-7)
    np.testing.assert_allclose(cal.positions, p, atol=1e-6)


def test_estimates_within_their_covariance_over_monte_carlo():
    rng = np.random.default_rng(1)
    truth = np.array([1.06, 0.25, 0.7])
    err, covs = [], []
    for _ in range(40):
        p, h, d, b, z = _simulate(rng, K=60)
        cal = calibrate_ranges(
            b,
            z,
            np.full(z.shape, 0.3),
            p,
            earlier=d,
            headings=h,
            estimate=("scale", "offset", "heading"),
            heading0=0.6,
            robust=False,
        )
        err.append(np.array([cal.scale, cal.offset, cal.heading]) - truth)
        covs.append(cal.cov)
        assert cal.sigma == pytest.approx(0.3, rel=0.2)
    err, covs = np.array(err), np.array(covs)
    nees = np.einsum("ni,ni->n", err, np.linalg.solve(covs, err[..., None])[..., 0])
    # 40 runs x 3 dof: the 99.9 % chi-square interval of the mean is about [1.9, 4.3]
    assert 1.9 < nees.mean() < 4.3, nees.mean()


def test_robust_calibration_ignores_outlying_ranges():
    rng = np.random.default_rng(2)
    p, h, d, b, z = _simulate(rng, sigma=0.1)
    bad = rng.random(z.shape) < 0.03
    z = np.where(bad, z + 8.0, z)
    kw = dict(earlier=d, headings=h, estimate=("scale", "offset", "heading"), heading0=0.6)
    robust = calibrate_ranges(b, z, np.full(z.shape, 0.1), p, **kw)
    plain = calibrate_ranges(b, z, np.full(z.shape, 0.1), p, robust=False, **kw)
    truth = np.array([1.06, 0.25, 0.7])
    sd = np.sqrt(np.diag(robust.cov))
    assert np.all(np.abs([robust.scale, robust.offset, robust.heading] - truth) < 3 * sd)
    assert abs(plain.scale - 1.06) > 5 * sd[0]


def test_calibration_input_errors():
    rng = np.random.default_rng(3)
    p, h, d, b, z = _simulate(rng, K=10)
    z2 = z.copy()
    z2[0, :2] = np.nan
    with pytest.raises(GeometryError, match="three ranges"):
        calibrate_ranges(b, z2, np.ones(z.shape), p)
    with pytest.raises(InputError, match="heading offset needs"):
        calibrate_ranges(b, z, np.ones(z.shape), p, estimate=("heading",))
    with pytest.raises(InputError, match="estimate"):
        calibrate_ranges(b, z, np.ones(z.shape), p, estimate=("gain",))
    with pytest.raises(InputError, match="positions0"):
        calibrate_ranges(b, z, np.ones(z.shape), p[:3])
