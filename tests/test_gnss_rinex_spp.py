"""Broadcast orbits and clocks against closed forms, the atmosphere models' textbook values, single-point
positioning of GEONET 0759 over its hour against the station's surveyed position, and the GNSS EKF:
consistency (NEES) on receivers simulated from its own motion model under the real GPS sky of GEONET 0759,
Doppler's effect on the velocity, and the filter over the station's hour."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from locmap.data.formats.rinex import read_navigation, read_observations
from locmap.geometry.wgs84 import ecef_to_enu, ecef_to_geodetic
from locmap.positioning.atmosphere import klobuchar, saastamoinen_zenith, tropo_mapping, troposphere
from locmap.positioning.ephemeris import (
    C_LIGHT,
    MU_GPS,
    OMEGA_E_GPS,
    Ephemerides,
    satellite_clock,
    satellite_position,
    transmit_states,
)
from locmap.positioning.gnss_ekf import PseudorangeRates, gnss_ekf, transition
from locmap.positioning.hatch import hatch_smooth
from locmap.positioning.spp import earth_rotated, spp

OBS = "gnss/rinex/07590920.05o"
NAV = "gnss/rinex/07590920.05n"


@pytest.fixture(scope="module")
def rinex(data):
    obs = read_observations(data / OBS)
    nav = read_navigation(data / NAV)
    return obs, nav, Ephemerides.from_records(nav.records)


def _one(eph: Ephemerides, k: int, **changes) -> Ephemerides:
    """Record ``k`` of ``eph`` alone, with some fields replaced."""
    values = {name: np.atleast_1d(getattr(eph, name)[k]).copy() for name in eph.__dataclass_fields__}
    values.update({name: np.atleast_1d(float(v)) for name, v in changes.items()})
    return Ephemerides.from_records(values)


def test_circular_orbit_is_kepler_closed_form(rinex):
    """e = 0 and no perturbations: radius A, motion at n = sqrt(mu / A^3) on a fixed inertial plane."""
    eph = _one(
        rinex[2], 0, e=0.0, crs=0.0, crc=0.0, cus=0.0, cuc=0.0, cis=0.0, cic=0.0, delta_n=0.0, idot=0.0
    )
    eph = _one(eph, 0, omega_dot=0.0)
    a = eph.sqrt_a[0] ** 2
    n = np.sqrt(MU_GPS / a**3)
    t = eph.t_oe[0] + np.linspace(-7200.0, 7200.0, 9)
    xyz, E = satellite_position(eph, np.zeros(len(t), int), t)
    np.testing.assert_allclose(np.linalg.norm(xyz, axis=1), a, rtol=1e-13)
    # into the inertial frame aligned with ECEF at the week start: rotate back by Omega_E (t - week start)
    ang = OMEGA_E_GPS * (t - eph.week[0] * 604800.0)
    c, s = np.cos(ang), np.sin(ang)
    inertial = np.column_stack([c * xyz[:, 0] - s * xyz[:, 1], s * xyz[:, 0] + c * xyz[:, 1], xyz[:, 2]])
    node = eph.omega0[0]
    inc = eph.i0[0]
    u = eph.m0[0] + n * (t - eph.t_oe[0]) + eph.omega[0]  # argument of latitude on a circle
    want = a * np.column_stack(
        [
            np.cos(u) * np.cos(node) - np.sin(u) * np.cos(inc) * np.sin(node),
            np.cos(u) * np.sin(node) + np.sin(u) * np.cos(inc) * np.cos(node),
            np.sin(u) * np.sin(inc),
        ]
    )
    np.testing.assert_allclose(inertial, want, atol=1e-5)
    np.testing.assert_allclose(
        satellite_clock(eph, [0], t[:1], E[:1], 0.0), eph.af0[0] + eph.af1[0] * (t[0] - eph.toc[0])
    )


def test_relativistic_term_and_vis_viva_on_a_real_record(rinex):
    """On a broadcast record without its harmonic perturbations: the clock's relativistic term equals
    -2 r.v / c^2 (IS-GPS-200 20.3.3.3.3.1) and the inertial speed obeys v^2 = mu (2 / r - 1 / a)."""
    eph = _one(rinex[2], 3, crs=0.0, crc=0.0, cus=0.0, cuc=0.0, cis=0.0, cic=0.0, idot=0.0, delta_n=0.0)
    assert eph.e[0] > 0.007
    t = eph.t_oe[0] + np.array([-5000.0, -100.0, 2500.0, 7000.0])
    h = 1.0
    idx = np.zeros(len(t), int)
    (p, E), (pp, _), (pm, _) = (satellite_position(eph, idx, t + d) for d in (0.0, h, -h))
    v = (pp - pm) / ((t + h) - (t - h))[
        :, None
    ]  # ECEF velocity; r.(omega x r) = 0, so r.v is the inertial one too
    rel = satellite_clock(eph, idx, t, E, 0.0) - (eph.af0[0] + eph.af1[0] * (t - eph.toc[0]))
    np.testing.assert_allclose(rel, -2.0 * np.sum(p * v, axis=1) / C_LIGHT**2, rtol=1e-6, atol=0)
    assert np.max(np.abs(rel)) * C_LIGHT > 4.0  # metres: the term matters
    w = np.array([0.0, 0.0, OMEGA_E_GPS - eph.omega_dot[0]])
    v_inertial = v + np.cross(w, p)  # the orbit plane turns at omega_dot - Omega_E in ECEF
    r = np.linalg.norm(p, axis=1)
    a = eph.sqrt_a[0] ** 2
    np.testing.assert_allclose(np.sum(v_inertial**2, axis=1), MU_GPS * (2 / r - 1 / a), rtol=1e-8)


def test_transmit_time_solves_the_pseudorange_equation(rinex):
    obs, _, eph = rinex
    k = 40
    p1 = obs.obs["C1"][k]
    have = np.isfinite(p1)
    sat = transmit_states(eph, obs.prn()[have], obs.t[k], p1[have])
    assert sat.valid.all()
    # t_tx = t_rx - P / c - dt_sv(t_tx), dt_sv with the L1 group delay
    _, E = satellite_position(eph, eph.select(obs.prn()[have], sat.t_tx), sat.t_tx)
    again = satellite_clock(eph, eph.select(obs.prn()[have], sat.t_tx), sat.t_tx, E, 1.0)
    np.testing.assert_allclose(sat.t_tx, obs.t[k] - p1[have] / C_LIGHT - again, atol=1e-12, rtol=0)
    np.testing.assert_allclose(sat.clock, again, atol=1e-15)
    rx = obs.approx_xyz
    rot = earth_rotated(sat.xyz, rx)
    tau = np.linalg.norm(sat.xyz - rx, axis=1) / C_LIGHT
    np.testing.assert_allclose(np.linalg.norm(rot[:, :2], axis=1), np.linalg.norm(sat.xyz[:, :2], axis=1))
    angle = np.arctan2(sat.xyz[:, 1], sat.xyz[:, 0]) - np.arctan2(rot[:, 1], rot[:, 0])
    np.testing.assert_allclose(angle, OMEGA_E_GPS * tau, rtol=1e-9)
    unknown = transmit_states(eph, [32], obs.t[k], [2.2e7])
    assert not unknown.valid[0] and np.isnan(unknown.xyz).all()


def test_atmosphere_models_textbook_values():
    zhd, zwd = saastamoinen_zenith(np.deg2rad(45.0), 0.0)
    assert zhd == pytest.approx(0.0022768 * 1013.25, rel=1e-12)  # 2.3070 m at sea level, 45 deg
    assert 0.05 < zwd < 0.3
    assert saastamoinen_zenith(np.deg2rad(45.0), 2000.0)[0] < 0.8 * zhd  # the pressure falls with height
    assert tropo_mapping(np.pi / 2) == pytest.approx(1.0, abs=1e-6)
    el = np.deg2rad([45.0, 30.0])
    np.testing.assert_allclose(tropo_mapping(el), 1 / np.sin(el), rtol=0.01)  # flat-Earth slant at high E
    assert troposphere(0.6, 0.0, np.deg2rad(5.0)) == pytest.approx(
        10.0 * sum(saastamoinen_zenith(0.6, 0.0)), rel=0.05
    )
    alpha, beta = [1.118e-08, 1.49e-08, -5.96e-08, -5.96e-08], [88060.0, 16380.0, -196600.0, -131100.0]
    f = 1.0 + 16.0 * (0.53 - 0.5) ** 3
    night = klobuchar(0.6, 2.4, 0.0, np.pi / 2, 0.0 - 43200.0 * 2.4 / np.pi, alpha, beta)
    assert night == pytest.approx(C_LIGHT * f * 5e-9, rel=1e-12)  # local midnight at the zenith: 5 ns
    noon = klobuchar(0.6, 2.4, 0.0, np.pi / 2, 50400.0 - 43200.0 * 2.4 / np.pi, alpha, beta)
    psi = 0.0137 / (0.5 + 0.11) - 0.022  # the pierce point's offset, northward at azimuth 0
    phi_m = 0.6 / np.pi + psi + 0.064 * np.cos((2.4 / np.pi - 1.617) * np.pi)
    amp = sum(a * phi_m**k for k, a in enumerate(alpha))
    assert noon == pytest.approx(C_LIGHT * f * (5e-9 + amp), rel=1e-9)  # the peak at 14:00 local time
    low = klobuchar(0.6, 2.4, 0.0, np.deg2rad(5.0), 50400.0 - 43200.0 * 2.4 / np.pi, alpha, beta)
    assert 2.5 < low / noon < 3.2  # the slant factor at 5 deg


def _run(rinex, **options):
    obs, nav, eph = rinex
    lat, lon, h = ecef_to_geodetic(obs.approx_xyz)
    prn, err, x = obs.prn(), [], None
    for k, t in enumerate(obs.t):
        f = spp(t, prn, obs.obs["C1"][k], eph, p2=obs.obs["P2"][k], ion_alpha=nav.ion_alpha,
                ion_beta=nav.ion_beta, x0=x, **options)  # fmt: skip
        x = f.fix.x
        err.append(ecef_to_enu(x[:3], lat, lon, h))
    err = np.array(err)
    return np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2)), np.sqrt(np.mean(err[:, 2] ** 2)), f


def test_spp_hour_of_0759_against_the_surveyed_position(rinex):
    """Code-only SPP with broadcast orbits, Klobuchar and Saastamoinen, 10 deg mask, elevation weights:
    measured horizontal 0.49 m, vertical 0.84 m, 3-D 0.97 m RMSE over the 120 epochs (a careful reference SPP
    reaches 1.01 m 3-D here); without either atmosphere model the height is off by metres."""
    horizontal, vertical, last = _run(rinex)
    assert horizontal < 0.6 and vertical < 1.0 and np.hypot(horizontal, vertical) < 1.05
    assert last.used.sum() >= 6 and np.all(np.rad2deg(last.elevation[last.used]) >= 10.0)
    assert 1.0 < last.dop.pdop < 4.0 and abs(last.fix.x[3]) < C_LIGHT * 0.01
    bare_h, bare_v, _ = _run(rinex, ionosphere="none", troposphere_model=False)
    assert bare_v > 10.0 * vertical and bare_h > horizontal


def test_raim_removes_an_injected_30_m_fault(rinex):
    """The error model's scale is taken from the first half hour's fault-free residuals (scale 0.28: the
    model is conservative); on every 5th epoch of the second half a 30 m fault is put on each used satellite's
    L1 code in turn. Measured with the L2 code picking the satellite to exclude: removed in all 77 trials (23
    with 7 or more satellites, 54 with 6). L1 alone: all 23 with 7 or more, but with 6 (two redundant) 45 of
    54: there pairs of satellites have residuals correlated to +-1 and the fault lands on the wrong one. No
    fault-free epoch loses a satellite."""
    obs, nav, eph = rinex
    options = dict(ion_alpha=nav.ion_alpha, ion_beta=nav.ion_beta)
    x, sse, dof = None, 0.0, 0
    for k in range(60):
        f = spp(obs.t[k], obs.prn(), obs.obs["C1"][k], eph, x0=x, **options)
        x = f.fix.x
        sse += np.sum((f.fix.residuals / f.sigma[f.used]) ** 2)
        dof += f.used.sum() - 4
    scale = np.sqrt(sse / dof)
    assert 0.1 < scale < 0.5
    removed, clean_exclusions = {(n, l2): [] for n in (6, 7) for l2 in (False, True)}, 0
    for k in range(60, 120, 5):
        p2 = obs.obs["P2"][k]
        clean = spp(
            obs.t[k], obs.prn(), obs.obs["C1"][k], eph, x0=x, p2=p2, raim=True, sigma_scale=scale, **options
        )
        clean_exclusions += clean.excluded.any()
        x = clean.fix.x
        for j in np.flatnonzero(clean.used):
            p = obs.obs["C1"][k].copy()
            p[j] += 30.0
            for l2 in (False, True):
                f = spp(
                    obs.t[k],
                    obs.prn(),
                    p,
                    eph,
                    x0=x,
                    p2=p2 if l2 else None,
                    raim=True,
                    sigma_scale=scale,
                    **options,
                )
                n = min(int(clean.used.sum()), 7)
                removed[n, l2].append(bool(f.excluded[j]) and f.excluded.sum() == 1)
    assert clean_exclusions == 0
    assert len(removed[7, True]) >= 15 and len(removed[6, True]) >= 40
    assert np.mean(removed[7, True]) >= 0.95 and np.mean(removed[6, True]) >= 0.95
    assert np.mean(removed[7, False]) >= 0.95 and 0.75 <= np.mean(removed[6, False]) < 0.95
    unchecked = spp(obs.t[70], obs.prn(), obs.obs["C1"][70] + 30.0 * (obs.prn() == 20), eph, x0=x, **options)
    assert not unchecked.excluded.any()


def test_hatch_filter_variance_closed_form_and_resets():
    """White code noise sigma, exact carrier: the smoothed error has variance sigma^2 / n while n grows and
    sigma^2 / (2 N - 1) at window N; a flagged slip, a gap and an unflagged 100 m jump each restart it."""
    rng = np.random.default_rng(7)
    n_epochs, n_sats, window, sigma, lam = 60, 4000, 10, 2.0, 0.19
    t = np.arange(n_epochs)[:, None]
    true = 2.2e7 + 800.0 * t + rng.uniform(-1e6, 1e6, n_sats)
    phase = (true + rng.uniform(0, 50, n_sats)) / lam  # an arbitrary integer-ambiguity offset per satellite
    code = true + sigma * rng.standard_normal(true.shape)
    smooth, count = hatch_smooth(code, phase, lam, window=window)
    err = smooth - true
    for k in (0, 3, 8):
        assert count[k, 0] == k + 1
        assert np.var(err[k]) == pytest.approx(sigma**2 / (k + 1), rel=0.1)
    steady = err[40:].ravel()
    assert np.var(steady) == pytest.approx(sigma**2 / (2 * window - 1), rel=0.1)
    slip = np.zeros(code.shape, dtype=bool)
    slip[30, 0] = True
    code[20, 1] = np.nan
    code[25:, 2] += 100.0
    phase[25:, 2] += 3.0  # the carrier jumps by 0.57 m, the code by 100 m: a slip no one flagged
    _, count = hatch_smooth(code, phase, lam, window=window, slip=slip)
    assert count[30, 0] == 1 and count[20, 1] == 0 and count[21, 1] == 1 and count[25, 2] == 1
    assert count[30, 3] == window


def test_hatch_smoothed_spp_on_0759(rinex):
    """Smoothing C1 with L1 over 5 epochs (150 s), restarting at the file's loss-of-lock flags: measured
    3-D RMSE 0.86 m against 0.97 m unsmoothed."""
    obs, nav, eph = rinex
    smooth, count = hatch_smooth(obs.obs["C1"], obs.obs["L1"], C_LIGHT / 1575.42e6, window=5,
                                 slip=(obs.lli["L1"] & 1) > 0)  # fmt: skip
    assert np.all(count[(obs.lli["L1"] & 1) > 0] <= 1)
    raw_h, raw_v, _ = _run(rinex)
    lat, lon, h = ecef_to_geodetic(obs.approx_xyz)
    err, x = [], None
    for k, t in enumerate(obs.t):
        f = spp(t, obs.prn(), smooth[k], eph, ion_alpha=nav.ion_alpha, ion_beta=nav.ion_beta, x0=x)
        x = f.fix.x
        err.append(ecef_to_enu(x[:3], lat, lon, h))
    err = np.array(err)
    three_d = np.sqrt(np.mean(np.sum(err**2, axis=1)))
    assert three_d < 0.95 * np.hypot(raw_h, raw_v)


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
