"""The Android GNSS loaders against the files: the 2021 derived format and the device_gnss.csv format (2022
onwards); their errors on malformed input; WLS with the 2023 corrections against the ground truth and the
phone's own fix, and GnssLogger files' errors (the 2021 log's malformed Fix line)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from locmap.data.datasets import detect_format, load_recording
from locmap.data.formats.gnss_log import read_gnss_log
from locmap.data.loaders.android import load_android
from locmap.data.loaders.android_gnss import load_android_gnss
from locmap.errors import FormatError, SettingsError
from locmap.geometry.wgs84 import ecef_to_enu, geodetic_to_ecef
from locmap.positioning.multilateration import multilaterate

FOLDER_2021 = "gnss/android"
NAME = "google_decimeter_2021__Pixel4"
FOLDER_2023 = "gnss/android2023"
PREFIX = "google_decimeter_2023__"


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_android_loader_matches_the_files(data):
    rec = load_recording("android2021", data_dir=data)
    rows = _rows(data / FOLDER_2021 / f"{NAME}_derived.csv")
    s = rec["pseudoranges"]
    assert len(s) == 7 and s.offsets[-1] == len(rows)
    labels = sorted({int(r["millisSinceGpsEpoch"]) for r in rows})
    # each epoch sits one label earlier (the hosts' correction): the raw log's one epoch is 1273529463442
    np.testing.assert_allclose(s.t, np.array([labels[0] - 1000] + labels[:-1]) / 1000.0)
    first = [r for r in rows if int(r["millisSinceGpsEpoch"]) == labels[0]]
    pr = [
        float(r["rawPrM"])
        + float(r["satClkBiasM"])
        - float(r["isrbM"])
        - float(r["ionoDelayM"])
        - float(r["tropoDelayM"])
        for r in first
    ]
    row = s.row(0)
    np.testing.assert_allclose(np.sort(row["pseudorange"]), np.sort(pr))
    np.testing.assert_allclose(np.sort(row["sigma"]), np.sort([float(r["rawPrUncM"]) for r in first]))
    assert row["sat_xyz"].shape == (len(first), 3)
    truth = _rows(data / FOLDER_2021 / f"{NAME}_ground_truth.csv")
    lat, lon, h = (
        np.deg2rad(float(truth[5]["latDeg"])),
        np.deg2rad(float(truth[5]["lngDeg"])),
        float(truth[5]["heightAboveWgs84EllipsoidM"]),
    )
    enu = ecef_to_enu(geodetic_to_ecef(lat, lon, h), *rec.metadata["enu_origin"])
    np.testing.assert_allclose(rec.groundtruth.xyz[5], enu, atol=1e-6)
    np.testing.assert_allclose(rec.groundtruth.xyz[0], 0.0, atol=1e-6)
    assert detect_format(data / FOLDER_2021) == "android" and rec.metadata["timing_outliers"] == 0


def _copy(data, folder, edit_derived=None, edit_truth=None):
    folder.mkdir(exist_ok=True)
    for suffix, edit in (("_derived.csv", edit_derived), ("_ground_truth.csv", edit_truth)):
        lines = (data / FOLDER_2021 / f"{NAME}{suffix}").read_text().splitlines()
        if edit:
            lines = edit(lines)
        (folder / f"{NAME}{suffix}").write_text("\n".join(lines) + "\n")
    return folder


def test_android_loader_errors_name_file_and_line(data, tmp_path):
    def bad_number(lines):
        f = lines[4].split(",")
        f[15] = "abc"
        lines[4] = ",".join(f)
        return lines

    with pytest.raises(FormatError, match=r"_derived\.csv:5: expected numbers"):
        load_android(_copy(data, tmp_path / "a", bad_number))
    with pytest.raises(FormatError, match=r"_ground_truth\.csv:1: header lacks column\(s\) latDeg"):
        load_android(_copy(data, tmp_path / "b", None, lambda ls: [ls[0].replace("latDeg", "lat")] + ls[1:]))
    with pytest.raises(FormatError, match="travel time"):
        load_android(
            _copy(
                data,
                tmp_path / "c",
                lambda ls: (
                    [ls[0]]
                    + [",".join(f[:6] + ["1.0E+18"] + f[7:]) for f in (line.split(",") for line in ls[1:])]
                ),
            )
        )
    with pytest.raises(SettingsError, match="no <NAME>_derived.csv"):
        load_android(tmp_path / "d")


def test_loader_matches_the_file(data):
    rec = load_recording("android2023", data_dir=data)
    assert detect_format(data / FOLDER_2023) == "android-gnss"
    rows = _rows(data / FOLDER_2023 / f"{PREFIX}device_gnss.csv")
    used = [r for r in rows if r["SignalType"] and r["RawPseudorangeMeters"]]
    s = rec["pseudoranges"]
    assert (
        len(s) == 5 and s.offsets[-1] == len(used) and rec.metadata["rows_dropped"] == len(rows) - len(used)
    )
    # one clock: GPS seconds; the file's own GPS arrival times agree to their rounding
    arrival = sorted({float(r["ArrivalTimeNanosSinceGpsEpoch"]) / 1e9 for r in used})
    np.testing.assert_allclose(s.t, arrival, atol=1e-3)
    np.testing.assert_allclose(rec.groundtruth.t, s.t, atol=1e-9)
    first = [r for r in used if r["utcTimeMillis"] == rows[0]["utcTimeMillis"]]
    row = s.row(0)
    types = rec.metadata["signal_types"]
    got = sorted(
        zip(
            row["svid"],
            row["constellation"],
            [types[k] for k in row["signal"]],
            row["pseudorange"],
            strict=True,
        )
    )
    want = sorted(
        (
            int(r["Svid"]),
            int(r["ConstellationType"]),
            r["SignalType"],
            float(r["RawPseudorangeMeters"])
            + float(r["SvClockBiasMeters"])
            - float(r["IsrbMeters"])
            - float(r["IonosphericDelayMeters"])
            - float(r["TroposphericDelayMeters"]),
        )
        for r in first
    )
    assert [g[:3] for g in got] == [w[:3] for w in want]  # GPS L1 and L5 of one satellite stay two signals
    np.testing.assert_allclose([g[3] for g in got], [w[3] for w in want], rtol=0, atol=1e-6)
    assert {"GPS_L1_CA", "GPS_L5_Q", "GAL_E1_C_P", "GAL_E5A_Q", "GLO_G1_CA"} == set(types)
    k = int(np.argmax(row["isrb"] != 0.0))
    assert row["isrb"][k] != 0.0 and np.isfinite(row["iono"]).all() and np.isfinite(row["tropo"]).all()
    assert np.all((row["elevation"] > 0) & (row["elevation"] < np.pi / 2)) and row["sat_xyz"].shape[1] == 3


def test_wls_with_the_given_corrections_against_truth_and_the_phone(data):
    """Plain weighted WLS (weights 1 / RawPseudorangeUncertaintyMeters^2, Sagnac) on one clock: measured
    horizontal RMSE 3.26 m over the 5 static epochs; it equals the phone's own WLS fix within 0.15 m."""
    rec = load_recording("android2023", data_dir=data)
    s = rec["pseudoranges"]
    origin = rec.metadata["enu_origin"]
    truth = rec.groundtruth.interpolate(s.t).xyz
    err, phone = [], []
    for i in range(len(s)):
        row = s.row(i)
        fix = multilaterate(row["sat_xyz"], row["pseudorange"], row["sigma"], earth_rotation=True)
        enu = ecef_to_enu(fix.x[:3], *origin)
        err.append(enu - truth[i])
        phone.append(ecef_to_enu(s["phone_xyz"][i], *origin) - enu)
    err, phone = np.array(err), np.array(phone)
    horizontal = np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2))
    assert 1.0 < horizontal < 3.5
    assert np.max(np.hypot(phone[:, 0], phone[:, 1])) < 0.15 and np.max(np.abs(phone[:, 2])) < 0.2


def test_gnss_log_malformed_line_is_named(data):
    with pytest.raises(FormatError, match=r"Pixel4_GnssLog\.txt:88: expected a number for AltitudeMeters"):
        read_gnss_log(data / "gnss/android/google_decimeter_2021__Pixel4_GnssLog.txt")
    log = read_gnss_log(data / FOLDER_2023 / f"{PREFIX}gnss_log.txt")
    device = _rows(data / FOLDER_2023 / f"{PREFIX}device_gnss.csv")
    assert len(log.raw["lines"]) == len(device)  # the hosts' file has a row per logged Raw measurement
    np.testing.assert_array_equal(log.raw["Svid"], [float(r["Svid"]) for r in device])
    np.testing.assert_array_equal(
        log.raw["ReceivedSvTimeNanos"], [float(r["ReceivedSvTimeNanos"]) for r in device]
    )


def test_loader_errors_name_file_and_line(data, tmp_path):
    lines = (data / FOLDER_2023 / f"{PREFIX}device_gnss.csv").read_text().splitlines()
    truth = (data / FOLDER_2023 / f"{PREFIX}ground_truth.csv").read_text()
    header = lines[0].split(",")
    col = header.index("RawPseudorangeMeters")
    f = lines[3].split(",")
    f[col] = "2.2e7x"
    (tmp_path / "device_gnss.csv").write_text("\n".join(lines[:3] + [",".join(f)] + lines[4:]) + "\n")
    (tmp_path / "ground_truth.csv").write_text(truth)
    with pytest.raises(FormatError, match=r"device_gnss\.csv:4: expected a number for RawPseudorangeMeters"):
        load_android_gnss(tmp_path)
    (tmp_path / "device_gnss.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "ground_truth.csv").write_text(truth.replace("AltitudeMeters", "Alt"))
    with pytest.raises(FormatError, match=r"ground_truth\.csv:1: header lacks column\(s\) AltitudeMeters"):
        load_android_gnss(tmp_path)
    with pytest.raises(SettingsError, match="no <PREFIX>device_gnss.csv"):
        load_android_gnss(tmp_path / "empty")
