"""The GNSS pipelines on real data: gnss-spp and gnss-ekf on GEONET 0759's hour against the station's header
coordinate (read here straight from the RINEX file, not through the loader), gnss-ekf and gnss-wls on the 2023
Android log, RAIM on an injected fault, the RINEX loader, and the run folder's clock states."""

from __future__ import annotations

import io

import numpy as np
import pytest

from locmap.data.datasets import detect_format, load_recording
from locmap.data.formats.rinex import read_navigation, read_observations
from locmap.data.loaders.rinex import load_rinex
from locmap.data.recording import Recording, Stream
from locmap.errors import SettingsError
from locmap.geometry.wgs84 import ecef_to_enu, ecef_to_geodetic
from locmap.pipelines import estimate, runner
from locmap.pipelines.registry import get
from locmap.positioning.ephemeris import Ephemerides
from locmap.positioning.multilateration import multilaterate
from locmap.positioning.spp import spp
from locmap.positioning.spp_batch import spp_batch

OBS = "gnss/rinex/07590920.05o"
NAV = "gnss/rinex/07590920.05n"


@pytest.fixture(scope="module")
def rinex(data):
    return load_recording("rinex0759", data_dir=data)


def _station_errors(data, result):
    """ENU errors (N, 3) of a Result's estimate.csv ECEF positions about the header's APPROX POSITION."""
    station = read_observations(data / OBS).approx_xyz
    xyz = np.loadtxt(io.BytesIO(result.files["estimate.csv"]), delimiter=",", skiprows=1)[:, 1:4]
    return ecef_to_enu(xyz, *ecef_to_geodetic(station))


def _rms(e):
    return np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)), np.sqrt(np.mean(e[:, 2] ** 2))


def test_rinex_loader_matches_the_file(data, rinex):
    obs = read_observations(data / OBS)
    s = rinex["observations"]
    assert detect_format(data / "gnss/rinex") == "rinex" and detect_format(data / OBS) == "rinex"
    np.testing.assert_array_equal(s.t, obs.t)
    j = list(obs.satellites).index("G07")
    row = s.row(70)
    k = np.flatnonzero(row["svid"] == 7)[0]
    assert row["C1"][k] == obs.obs["C1"][70, j] and row["constellation"][k] == 1
    assert s.offsets[-1] == int(np.sum(np.isfinite(obs.obs["C1"]) | np.isfinite(obs.obs["L1"])))
    lat, lon, h = ecef_to_geodetic(obs.approx_xyz)
    np.testing.assert_allclose(rinex.metadata["enu_origin"], (lat, lon, h), rtol=0, atol=1e-12)
    assert np.all(rinex.groundtruth.xyz == 0.0) and len(rinex.groundtruth) == 120
    # an excerpt keeps the ephemerides fitted before its first epoch
    late = rinex.excerpt(3000.0)
    assert len(late["observations"]) == 20 and late.metadata["ephemerides"] == rinex.metadata["ephemerides"]
    np.testing.assert_allclose(
        estimate("gnss-spp", late).mean, estimate("gnss-spp", rinex).mean[100:], atol=1e-3
    )


def test_rinex_loader_errors(data, tmp_path):
    (tmp_path / "a.05o").write_bytes((data / OBS).read_bytes())
    with pytest.raises(SettingsError, match="no RINEX observation file with a navigation file"):
        load_rinex(tmp_path)
    with pytest.raises(SettingsError, match=r"a\.05o: no RINEX navigation file beside it"):
        load_rinex(tmp_path / "a.05o")


def test_gnss_spp_over_the_0759_hour(data, rinex):
    """Measured: 0.489 m horizontal, 0.843 m vertical, 3-D 0.974 m (the issue asks at most 1.05 m); without
    the ionosphere and troposphere models 14.1 m (a careful reference SPP: about 6 m without ionosphere)."""
    r = estimate("gnss-spp", rinex)
    h, v = _rms(_station_errors(data, r))
    assert h < 0.55 and v < 0.9 and np.hypot(h, v) <= 1.05
    assert r.states.labels == ("clock_bias",) and r.states.units == ("m",)
    bare = estimate("gnss-spp", rinex, ionosphere="none", troposphere=False)
    assert np.hypot(*_rms(_station_errors(data, bare))) > 5.0
    smooth = estimate("gnss-spp", rinex, hatch_window=5)  # measured 0.859 m
    assert np.hypot(*_rms(_station_errors(data, smooth))) < np.hypot(h, v)


def test_gnss_spp_raim_on_an_injected_fault(rinex):
    """30 m on PRN 28 over the second half hour: without RAIM the error there is 20 m RMS (measured), with
    RAIM (error model scaled by 0.28, its fit to the clean residuals) 1.84 m, one satellite excluded in each
    faulted epoch; on the clean hour RAIM excludes nothing and leaves every fix as it was (to the 3 mm between
    spp per epoch and the batched solver that runs without RAIM)."""
    s = rinex["observations"]
    epoch = np.repeat(np.arange(len(s)), np.diff(s.offsets))
    c1 = s.ragged["C1"] + 30.0 * ((s.ragged["svid"] == 28) & (epoch >= 60))
    faulty = Recording(
        rinex.name,
        {"observations": Stream(s.t, s.fields, {**s.ragged, "C1": c1}, s.offsets)},
        groundtruth=rinex.groundtruth,
        metadata=rinex.metadata,
    )
    plain = estimate("gnss-spp", faulty)
    checked = estimate("gnss-spp", faulty, raim=True, sigma_scale=0.28)
    err_plain = np.sqrt(np.mean(np.sum(plain.mean[60:] ** 2, axis=1)))
    err_raim = np.sqrt(np.mean(np.sum(checked.mean[60:] ** 2, axis=1)))
    assert err_raim < 0.15 * err_plain
    assert checked.counters["satellites_excluded"] == 60
    clean = estimate("gnss-spp", rinex, raim=True, sigma_scale=0.28)
    assert clean.counters["satellites_excluded"] == 0
    np.testing.assert_allclose(clean.mean, estimate("gnss-spp", rinex).mean, atol=5e-3)  # batched without


def test_gnss_ekf_over_the_0759_hour(data, rinex, tmp_path):
    """Defaults (accel 1 m^2/s^3): measured 0.487 m horizontal, 0.848 m vertical; with a static station's
    process noise (1e-4) and the error model's fitted scale 0.28: 0.478 / 0.796 m. The run folder's
    states.npz holds velocity, clock bias and drift with units."""
    h, v = _rms(_station_errors(data, estimate("gnss-ekf", rinex)))
    assert h < 0.55 and v < 0.9
    static = estimate("gnss-ekf", rinex, accel_psd=1e-4, bias_psd=1e3, sigma_scale=0.28)
    hs, vs = _rms(_station_errors(data, static))
    assert np.hypot(hs, vs) < np.hypot(h, v) and np.hypot(hs, vs) < 0.97
    m = runner.run(
        get("gnss-ekf"), rinex.excerpt(0.0, 600.0), {}, tmp_path / "run", dataset="rinex0759", report=False
    )
    assert m["kind"] == "position3" and m["frame"] == "enu" and "vertical_rmse_m" in m
    st = np.load(tmp_path / "run" / "states.npz")
    assert list(st["labels"]) == ["vx", "vy", "vz", "clock_bias", "clock_drift"]
    assert list(st["units"]) == ["m/s", "m/s", "m/s", "m", "m/s"] and st["values"].shape == (20, 5)


def test_gnss_ekf_and_wls_on_the_2023_phone_log(data):
    """gnss-ekf uses the pseudorange rates (Doppler) and stands still (static phone: speed under 0.5 m/s).
    gnss-wls per epoch (smoother none): every epoch passes the chi-square residual test, so the fix is plain
    weighted WLS (measured 3.249 m horizontal; the phone's own 3.247 m; the loss everywhere 3.618 m)."""
    rec = load_recording("android2023", data_dir=data)
    ekf = estimate("gnss-ekf", rec)
    assert ekf.counters["rates_used"] > 100
    assert np.all(np.linalg.norm(ekf.states.values[:, :3], axis=1) < 0.5)
    wls = estimate("gnss-wls", rec, smoother="none")
    assert wls.counters["epochs_robust"] == 0
    s = rec["pseudoranges"]
    for i in range(len(s)):
        row = s.row(i)
        fix = multilaterate(row["sat_xyz"], row["pseudorange"], row["sigma"], earth_rotation=True)
        np.testing.assert_allclose(
            wls.mean[i], ecef_to_enu(fix.x[:3], *rec.metadata["enu_origin"]), atol=1e-3
        )
    always = estimate("gnss-wls", rec, robust_when="always")
    assert always.counters["epochs_robust"] == len(s)
    old = estimate("gnss-wls", load_recording("android2021", data_dir=data))
    assert old.counters["epochs_robust"] == 6  # a GLONASS pseudorange 5 sigma off fails the test


@pytest.mark.parametrize("options", [{}, {"weighting": "equal", "ionosphere": "none"}])
def test_batched_spp_equals_spp_per_epoch(data, options):
    """spp_batch solves the hour's epochs at once with spp's model: every fix within 5 mm of spp's (measured
    1.8 mm; spp ends its passes once the fix moves under 10 m), and an epoch left with 3 satellites is NaN."""
    obs = read_observations(data / OBS)
    nav = read_navigation(data / NAV)
    eph = Ephemerides.from_records(nav.records)
    p1 = obs.obs["C1"].copy()
    p1[5, np.argsort(np.isnan(p1[5]))[3:]] = np.nan  # epoch 5 keeps 3 satellites
    kw = dict(ion_alpha=nav.ion_alpha, ion_beta=nav.ion_beta, **options)
    batch = spp_batch(obs.t, obs.prn(), p1, eph, **kw)
    x = None
    for k in range(len(obs.t)):
        if k == 5:
            assert np.all(np.isnan(batch.x[k])) and not batch.used[k].any()
            continue
        f = spp(obs.t[k], obs.prn(), p1[k], eph, x0=x, **kw)
        x = f.fix.x
        assert np.max(np.abs(batch.x[k] - x)) < 5e-3
        np.testing.assert_array_equal(batch.used[k], f.used)
