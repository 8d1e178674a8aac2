"""The GNSS EKF: consistency (NEES) on receivers simulated from its own motion model under the real GPS sky of
GEONET 0759, Doppler's effect on the velocity, and the filter over the station's hour."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from locmap.data.formats.rinex import read_navigation, read_observations
from locmap.geometry.wgs84 import ecef_to_enu, ecef_to_geodetic
from locmap.positioning.ephemeris import C_LIGHT, Ephemerides, satellite_position
from locmap.positioning.gnss_ekf import PseudorangeRates, gnss_ekf, transition
from locmap.positioning.spp import spp

OBS = "gnss/rinex/07590920.05o"
NAV = "gnss/rinex/07590920.05n"


@pytest.fixture(scope="module")
def rinex(data):
    obs = read_observations(data / OBS)
    nav = read_navigation(data / NAV)
    return obs, nav, Ephemerides.from_records(nav.records)


def _sky(rinex, t):
    """Positions and velocities (k, M, 3) of the satellites 0759 used at its first epoch, at times t."""
    obs, nav, eph = rinex
    first = spp(obs.t[0], obs.prn(), obs.obs["C1"][0], eph, ion_alpha=nav.ion_alpha, ion_beta=nav.ion_beta)
    idx = eph.select(obs.prn()[first.used], obs.t[0])
    pos, vel = [], []
    for tk in t:
        p, _ = satellite_position(eph, idx, np.full(len(idx), tk))
        a, _ = satellite_position(eph, idx, np.full(len(idx), tk + 0.5))
        b, _ = satellite_position(eph, idx, np.full(len(idx), tk - 0.5))
        pos.append(p)
        vel.append(a - b)
    return obs.approx_xyz, np.array(pos), np.array(vel)


def _simulate(rng, start, pos, vel, t, q, sigma, rate_sigma):
    """A truth drawn from the filter's own model and its measurements."""
    x = np.concatenate([start, rng.normal(0.0, 10.0, 3), [rng.normal(0.0, 100.0), rng.normal(0.0, 10.0)]])
    truth, rho, rate = [], [], []
    for k in range(len(t)):
        if k:
            F, Q = transition(t[k] - t[k - 1], *q)
            x = F @ x + rng.multivariate_normal(np.zeros(8), Q)
        truth.append(x)
        h, _ = PseudorangeRates(pos[k], pos[k], vel[k]).h_and_jacobian(x)
        m = len(pos[k])
        rho.append(h[:m] + sigma * rng.standard_normal(m))
        rate.append(h[m:] + rate_sigma * rng.standard_normal(m))
    return np.array(truth), rho, rate


def test_nees_is_chi_square_on_its_own_model(rinex):
    """30 simulated runs of 40 s: the 8-state NEES averaged over runs and epochs lies inside the 99 % band of
    chi-square(8 * 30 * 40) / (30 * 40) (measured 8.14 in [7.71, 8.30]); with Doppler the velocity error is
    under a tenth of that without (measured 0.10 against 1.55 m/s after the first 10 s)."""
    start = rinex[0].approx_xyz
    t = rinex[0].t[0] + np.arange(40.0)
    _, pos, vel = _sky(rinex, t)
    q, sigma, rate_sigma = (0.5, 4.0, 0.04), 2.0, 0.05
    rng = np.random.default_rng(3)
    nees, vel_err, vel_err_code = [], [], []
    for _ in range(30):
        truth, rho, rate = _simulate(rng, start, pos, vel, t, q, sigma, rate_sigma)
        sig = [np.full(len(r), sigma) for r in rho]
        rate_sig = [np.full(len(r), rate_sigma) for r in rate]
        doppler = dict(rate_satellites=list(pos), rate_velocities=list(vel), rates=rate, rate_sigmas=rate_sig)
        run = gnss_ekf(t, list(pos), rho, sig, accel_psd=q[0], bias_psd=q[1], drift_psd=q[2], **doppler)
        e = truth - run.mean
        nees.extend(np.einsum("ki,kij,kj->k", e, np.linalg.inv(run.cov), e))
        vel_err.append(np.linalg.norm(e[10:, 3:6], axis=1))
        code = gnss_ekf(t, list(pos), rho, sig, accel_psd=q[0], bias_psd=q[1], drift_psd=q[2])
        vel_err_code.append(np.linalg.norm((truth - code.mean)[10:, 3:6], axis=1))
    dof = 8 * len(nees)
    lo, hi = chi2.ppf([0.005, 0.995], dof) / len(nees)
    assert lo < np.mean(nees) < hi
    assert np.mean(vel_err) < 0.1 * np.mean(vel_err_code)


def test_ekf_over_the_0759_hour(rinex):
    """Static station, pseudoranges corrected as SPP does, sigmas of the error model times its fitted scale
    0.28, nearly no acceleration: measured 3-D RMSE 0.93 m against SPP's 0.97 m; NIS per measurement 1.5."""
    obs, nav, eph = rinex
    lat, lon, h = ecef_to_geodetic(obs.approx_xyz)
    sats, rhos, sigs, x = [], [], [], None
    for k, t in enumerate(obs.t):
        f = spp(t, obs.prn(), obs.obs["C1"][k], eph, ion_alpha=nav.ion_alpha, ion_beta=nav.ion_beta, x0=x)
        x = f.fix.x
        u = f.used
        sats.append(f.sat_xyz[u])
        rhos.append((obs.obs["C1"][k] + C_LIGHT * f.sat_clock - f.iono - f.tropo)[u])
        sigs.append(0.28 * f.sigma[u])
    run = gnss_ekf(obs.t, sats, rhos, sigs, accel_psd=1e-4, bias_psd=1e3, drift_psd=10.0)
    err = ecef_to_enu(run.mean[:, :3], lat, lon, h)
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.97
    assert np.all(np.linalg.norm(run.mean[:, 3:6], axis=1) < 0.1)  # the station stands still
    assert 0.5 < np.nansum(run.nis) / run.dof.sum() < 3.0
