"""The MINES log: line count, a known row, constants, errors."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.data.loaders.mines import load_mines
from locmap.errors import FormatError


@pytest.fixture(scope="module")
def mines(data):
    path = data / "mines" / "exp1.dat"
    return load_mines(path), open(path).read().splitlines()


def test_one_scan_and_one_tick_event_per_line(mines):
    rec, lines = mines
    assert len(lines) == 756 and {len(line.split()) for line in lines} == {707}
    assert len(rec["scans"]) == len(rec["ticks"]) == 756
    np.testing.assert_array_equal(np.diff(rec["scans"].offsets), 683)


def test_known_rows(mines):
    rec, lines = mines
    for k in (0, 400, 755):
        tokens = lines[k].split()
        assert rec["ticks"].t[k] == int(tokens[0]) * 1e-6
        assert (rec["ticks"]["left"][k], rec["ticks"]["right"][k]) == (int(tokens[2]), int(tokens[3]))
        np.testing.assert_allclose(
            rec["scans"].row(k)["ranges"], np.array(tokens[24:], dtype=float) / 1000, rtol=1e-15
        )
    # the first line: 212387282 14710 29221 25178 ...
    assert (
        rec["scans"].t[0] == 212.387282
        and rec["ticks"]["left"][0] == 29221
        and rec["ticks"]["right"][0] == 25178
    )


def test_geometry_and_constants(mines):
    rec, _ = mines
    s = rec["scans"]
    span = s["angle_increment"][0] * 682
    np.testing.assert_allclose([s["angle_min"][0], span], [-np.deg2rad(120), np.deg2rad(240)], rtol=1e-15)
    m = rec.metadata
    assert (m["wheel_radius_m"], m["half_axle_m"]) == (0.077, 0.165)
    # the README: degrees of wheel rotation = ticks * 180 / 2000, so a revolution is 360 degrees of ticks
    assert m["ticks_per_revolution"] * 180 / 2000 == 360
    assert rec.groundtruth is None and 10.0 < rec.summary()["streams"]["scans"]["rate_hz"] < 10.3


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t[:-1], "expected 707 columns"),
        (lambda t: t[:2] + ["12.5"] + t[3:], "whole numbers"),
        (lambda t: t[:30] + ["abc"] + t[31:], "expected a finite number, got 'abc'"),
        (lambda t: t[:30] + ["-4"] + t[31:], "negative range"),
    ],
)
def test_malformed_lines_name_the_line(tmp_path, edit, message):
    good = ["100", "0", "5", "6"] + ["0"] * 20 + ["1000"] * 683
    p = tmp_path / "bad.dat"
    p.write_text(" ".join(good) + "\n" + " ".join(edit(["200", *good[1:]])) + "\n")
    with pytest.raises(FormatError, match=message) as e:
        load_mines(p)
    assert e.value.line == 2


def test_time_going_backwards_is_an_error(tmp_path):
    row = ["0"] * 24 + ["1000"] * 683
    p = tmp_path / "back.dat"
    p.write_text(" ".join(["200", *row[1:]]) + "\n" + " ".join(["100", *row[1:]]) + "\n")
    with pytest.raises(FormatError, match="backwards") as e:
        load_mines(p)
    assert e.value.line == 2
