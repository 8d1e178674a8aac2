"""WGS-84: geodetic <-> ECEF <-> ENU/NED, against exact points, Heikkinen's closed-form inverse (written out
here independently of the library's Bowring-plus-fixed-point iteration) and the ellipsoid's geometry."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from locmap.errors import InputError
from locmap.geometry import wgs84
from locmap.geometry.angles import wrap

GEONET_0759 = np.array([-3976219.5082, 3382372.5671, 3652512.9849])  # RINEX header, APPROX POSITION XYZ

lats = st.floats(-np.pi / 2, np.pi / 2)
lons = st.floats(-np.pi, np.pi, exclude_max=True)
heights = st.floats(-10_000.0, 3.0e7)  # the Dead Sea shore to above the GNSS orbits


def heikkinen(xyz):
    """Closed-form ECEF -> geodetic (Heikkinen 1982, as given by Zhu 1994); not valid on the polar axis."""
    a, b, e2 = wgs84.A, wgs84.B, wgs84.E2
    ep2 = (a * a - b * b) / (b * b)
    x, y, z = xyz[..., 0], xyz[..., 1], xyz[..., 2]
    p = np.hypot(x, y)
    F = 54.0 * b * b * z * z
    G = p * p + (1.0 - e2) * z * z - e2 * (a * a - b * b)
    c = e2 * e2 * F * p * p / G**3
    s = np.cbrt(1.0 + c + np.sqrt(c * c + 2.0 * c))
    k = s + 1.0 + 1.0 / s
    P = F / (3.0 * k * k * G * G)
    Q = np.sqrt(1.0 + 2.0 * e2 * e2 * P)
    r0 = -P * e2 * p / (1.0 + Q) + np.sqrt(
        0.5 * a * a * (1.0 + 1.0 / Q) - P * (1.0 - e2) * z * z / (Q * (1.0 + Q)) - 0.5 * P * p * p
    )
    U = np.hypot(p - e2 * r0, z)
    V = np.sqrt((p - e2 * r0) ** 2 + (1.0 - e2) * z * z)
    z0 = b * b * z / (a * V)
    return np.arctan((z + ep2 * z0) / p), np.arctan2(y, x), U * (1.0 - b * b / (a * V))


def test_constants():
    assert wgs84.B == pytest.approx(6356752.314245, abs=1e-6)
    assert wgs84.E2 == pytest.approx(6.69437999014e-3, rel=1e-11)


def test_geonet_station_0759():
    lat, lon, h = wgs84.ecef_to_geodetic(GEONET_0759)
    # near 35.16 N, 139.61 E (Kanagawa, Japan), about 70 m above the ellipsoid
    assert np.rad2deg(lat) == pytest.approx(35.16088, abs=1e-4)
    assert np.rad2deg(lon) == pytest.approx(139.61384, abs=1e-4)
    assert h == pytest.approx(70.15, abs=0.01)
    ref_lat, ref_lon, ref_h = heikkinen(GEONET_0759)
    assert abs(lat - ref_lat) * wgs84.A < 1e-4 and abs(lon - ref_lon) * wgs84.A < 1e-4
    assert h == pytest.approx(ref_h, abs=1e-4)
    np.testing.assert_allclose(wgs84.geodetic_to_ecef(lat, lon, h), GEONET_0759, rtol=0, atol=1e-6)


def test_exact_points():
    A, B = wgs84.A, wgs84.B
    cases = [
        ([A, 0, 0], (0.0, 0.0, 0.0)),
        ([0, A + 5.0, 0], (0.0, np.pi / 2, 5.0)),
        ([-A, 0, 0], (0.0, -np.pi, 0.0)),
        ([0, 0, B], (np.pi / 2, 0.0, 0.0)),
        ([0, 0, -B - 100.0], (-np.pi / 2, 0.0, 100.0)),
    ]
    for xyz, (lat, lon, h) in cases:
        got = wgs84.ecef_to_geodetic(np.array(xyz, float))
        assert got[0] == pytest.approx(lat, abs=1e-15)
        assert wrap(got[1] - lon) == pytest.approx(0.0, abs=1e-15)
        assert got[2] == pytest.approx(h, abs=1e-8)
        np.testing.assert_allclose(wgs84.geodetic_to_ecef(lat, lon, h), xyz, rtol=0, atol=1e-8)


@given(lats, lons, heights)
def test_geodetic_ecef_round_trip_below_a_millimetre(lat, lon, h):
    xyz = wgs84.geodetic_to_ecef(lat, lon, h)
    lat2, lon2, h2 = wgs84.ecef_to_geodetic(xyz)
    _, n = wgs84.radii_of_curvature(lat)
    assert abs(lat2 - lat) * (n + h) < 1e-4  # metres along the meridian
    assert abs(wrap(lon2 - lon)) * (n + h) * np.cos(lat) < 1e-4  # metres along the parallel
    assert abs(h2 - h) < 1e-4


@pytest.mark.parametrize("offset", [0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3])
def test_round_trip_near_the_poles(offset):
    h = np.array([-1e4, 0.0, 1e3, 2e7])
    for lat in (np.pi / 2 - offset, -np.pi / 2 + offset):
        xyz = wgs84.geodetic_to_ecef(lat, 0.7, h)
        lat2, _, h2 = wgs84.ecef_to_geodetic(xyz)
        np.testing.assert_allclose((lat2 - lat) * (wgs84.A + h), 0.0, atol=1e-5)
        np.testing.assert_allclose(h2, h, atol=1e-5)


def test_agrees_with_heikkinen_everywhere_off_the_axis():
    rng = np.random.default_rng(13)
    # Heikkinen's square root goes negative by rounding within ~1e-7 rad of the axis; stay clear of it there
    lat = np.concatenate([rng.uniform(-np.pi / 2, np.pi / 2, 2000), np.pi / 2 - np.logspace(-5, -2, 20)])
    lon = rng.uniform(-np.pi, np.pi, lat.size)
    h = rng.uniform(-1e4, 1e6, lat.size)
    xyz = wgs84.geodetic_to_ecef(lat, lon, h)
    ours, ref = wgs84.ecef_to_geodetic(xyz), heikkinen(xyz)
    assert np.max(np.abs(ours[0] - ref[0])) * wgs84.A < 1e-4
    np.testing.assert_allclose(ours[1], ref[1], atol=1e-15)
    np.testing.assert_allclose(ours[2], ref[2], atol=1e-4)
    np.testing.assert_allclose(ours[2], h, atol=1e-6)


@given(lats, lons)
def test_enu_axes_are_the_ellipsoids_east_north_and_normal(lat, lon):
    R = wgs84.R_enu_ecef(lat, lon)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0)
    x, y, z = wgs84.geodetic_to_ecef(lat, lon, 0.0)
    normal = np.array([x / wgs84.A**2, y / wgs84.A**2, z / wgs84.B**2])
    np.testing.assert_allclose(R[2], normal / np.linalg.norm(normal), atol=1e-9)
    d = 1e-7
    north = wgs84.geodetic_to_ecef(min(lat + d, np.pi / 2), lon, 0) - wgs84.geodetic_to_ecef(lat - d, lon, 0)
    np.testing.assert_allclose(R[1], north / np.linalg.norm(north), atol=1e-6)
    if np.cos(lat) > 1e-3:
        east = wgs84.geodetic_to_ecef(lat, lon + d, 0) - wgs84.geodetic_to_ecef(lat, lon - d, 0)
        np.testing.assert_allclose(R[0], east / np.linalg.norm(east), atol=1e-6)


def test_local_offsets_match_the_radii_of_curvature():
    lat0, lon0, h0 = np.deg2rad(35.16), np.deg2rad(139.61), 70.0
    M, N = wgs84.radii_of_curvature(lat0)
    d = 1e-6  # rad: about 6 m
    up = wgs84.ecef_to_enu(wgs84.geodetic_to_ecef(lat0, lon0, h0 + 10.0), lat0, lon0, h0)
    np.testing.assert_allclose(up, [0.0, 0.0, 10.0], atol=1e-8)
    north = wgs84.ecef_to_enu(wgs84.geodetic_to_ecef(lat0 + d, lon0, h0), lat0, lon0, h0)
    np.testing.assert_allclose(north, [0.0, (M + h0) * d, 0.0], atol=1e-5)
    east = wgs84.ecef_to_ned(wgs84.geodetic_to_ecef(lat0, lon0 + d, h0), lat0, lon0, h0)
    np.testing.assert_allclose(east, [0.0, (N + h0) * np.cos(lat0) * d, 0.0], atol=1e-5)
    assert wgs84.radii_of_curvature(0.0)[0] == pytest.approx(wgs84.A * (1 - wgs84.E2))
    np.testing.assert_allclose(wgs84.radii_of_curvature(np.pi / 2), wgs84.A**2 / wgs84.B)


@given(lats, lons, st.floats(-1e3, 1e4), st.tuples(*[st.floats(-1e5, 1e5)] * 3).map(np.array))
def test_local_frame_round_trips_and_ned_is_enu_reordered(lat, lon, h, local):
    xyz = wgs84.enu_to_ecef(local, lat, lon, h)
    np.testing.assert_allclose(wgs84.ecef_to_enu(xyz, lat, lon, h), local, atol=1e-6)
    ned = wgs84.ecef_to_ned(xyz, lat, lon, h)
    np.testing.assert_allclose(ned, [local[1], local[0], -local[2]], atol=1e-6)
    np.testing.assert_allclose(wgs84.ned_to_ecef(ned, lat, lon, h), xyz, rtol=0, atol=1e-6)
    distance = np.linalg.norm(xyz - wgs84.geodetic_to_ecef(lat, lon, h))
    np.testing.assert_allclose(distance, np.linalg.norm(local), rtol=1e-12, atol=1e-6)


def test_vectorized_over_leading_axes():
    rng = np.random.default_rng(14)
    lat, lon, h = rng.uniform(-1.5, 1.5, (4, 5)), rng.uniform(-3, 3, (4, 5)), rng.uniform(0, 100, (4, 5))
    xyz = wgs84.geodetic_to_ecef(lat, lon, h)
    assert xyz.shape == (4, 5, 3)
    back = wgs84.ecef_to_geodetic(xyz)
    np.testing.assert_allclose(np.stack(back), np.stack([lat, lon, h]), atol=1e-6)
    enu = wgs84.ecef_to_enu(xyz, 0.6, 2.4, 10.0)  # one reference point for all
    assert enu.shape == (4, 5, 3)
    np.testing.assert_allclose(enu[3, 2], wgs84.ecef_to_enu(xyz[3, 2], 0.6, 2.4, 10.0))
    np.testing.assert_allclose(wgs84.enu_to_ecef(enu, 0.6, 2.4, 10.0), xyz, rtol=0, atol=1e-6)
    per_point = wgs84.ecef_to_ned(xyz, lat, lon, h)  # each point in its own frame: the origin
    np.testing.assert_allclose(per_point, 0.0, atol=1e-6)
    assert wgs84.R_enu_ecef(lat, 0.3).shape == (4, 5, 3, 3)


def test_bad_shapes_raise_input_error():
    with pytest.raises(InputError, match="xyz"):
        wgs84.ecef_to_geodetic(np.zeros((5, 2)))
    with pytest.raises(InputError, match="enu"):
        wgs84.enu_to_ecef(np.zeros(2), 0.0, 0.0, 0.0)
    with pytest.raises(InputError, match="do not broadcast"):
        wgs84.geodetic_to_ecef(np.zeros(3), np.zeros(4), 0.0)
    with pytest.raises(InputError, match="reference point"):
        wgs84.ecef_to_enu(np.zeros((3, 3)), np.zeros(2), 0.0, 0.0)
