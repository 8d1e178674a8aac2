"""The Android GNSS 2021 derived loader against the files, and its errors on malformed input."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from locmap.data.datasets import detect_format, load_recording
from locmap.data.loaders.android import load_android
from locmap.errors import FormatError, SettingsError
from locmap.geometry.wgs84 import ecef_to_enu, geodetic_to_ecef

FOLDER = "gnss/android"
NAME = "google_decimeter_2021__Pixel4"


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_android_loader_matches_the_files(data):
    rec = load_recording("android2021", data_dir=data)
    rows = _rows(data / FOLDER / f"{NAME}_derived.csv")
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
    truth = _rows(data / FOLDER / f"{NAME}_ground_truth.csv")
    lat, lon, h = (
        np.deg2rad(float(truth[5]["latDeg"])),
        np.deg2rad(float(truth[5]["lngDeg"])),
        float(truth[5]["heightAboveWgs84EllipsoidM"]),
    )
    enu = ecef_to_enu(geodetic_to_ecef(lat, lon, h), *rec.metadata["enu_origin"])
    np.testing.assert_allclose(rec.groundtruth.xyz[5], enu, atol=1e-6)
    np.testing.assert_allclose(rec.groundtruth.xyz[0], 0.0, atol=1e-6)
    assert detect_format(data / FOLDER) == "android" and rec.metadata["timing_outliers"] == 0


def _copy(data, folder, edit_derived=None, edit_truth=None):
    folder.mkdir(exist_ok=True)
    for suffix, edit in (("_derived.csv", edit_derived), ("_ground_truth.csv", edit_truth)):
        lines = (data / FOLDER / f"{NAME}{suffix}").read_text().splitlines()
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
