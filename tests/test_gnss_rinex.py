"""RINEX 2.10 and 3.04 observation and navigation readers against the files' text, and their errors."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pytest

from locmap.data.formats.gnss_time import gps_seconds, unix_millis_to_gps
from locmap.data.formats.rinex import NAV_FIELDS, read_navigation, read_observations
from locmap.errors import FormatError

OBS = "gnss/rinex/07590920.05o"
NAV = "gnss/rinex/07590920.05n"
FIXTURES = Path(__file__).parent / "data" / "gnss"
OBS3 = FIXTURES / "0759_3epochs.05o.rnx"  # the first 3 epochs of OBS in RINEX 3.04, an event, a made-up E11
NAV3 = FIXTURES / "0759_3records.05n.rnx"  # the first 3 records of NAV in RINEX 3.04 and a made-up R01


def test_gps_seconds_against_datetime():
    epoch = dt.datetime(1980, 1, 6)
    for when in (
        dt.datetime(2005, 4, 2, 0, 0, 30),
        dt.datetime(2023, 9, 7, 18, 59, 58),
        dt.datetime(1999, 8, 22),
    ):
        want = (when - epoch).total_seconds()
        assert gps_seconds(when.year, when.month, when.day, when.hour, when.minute, when.second) == want
    # GPS - UTC: 13 s in 2005, 18 s since 2017; none before the first leap second (1981-07-01)
    unix = dt.datetime(2005, 4, 2, tzinfo=dt.UTC).timestamp() * 1000
    assert unix_millis_to_gps(unix) == gps_seconds(2005, 4, 2) + 13
    assert unix_millis_to_gps(1694113198000) == 1378148416.0  # Android 2023: ArrivalTimeNanosSinceGpsEpoch
    assert unix_millis_to_gps(315964800000 + 1000) == 1.0


def test_rinex2_observations_match_the_text(data):
    obs = read_observations(data / OBS)
    assert obs.version == 2.10 and obs.marker == "0759" and obs.interval == 30.0
    np.testing.assert_array_equal(obs.approx_xyz, [-3976219.5082, 3382372.5671, 3652512.9849])
    assert obs.codes == {"G": ("L1", "C1", "L2", "P2")}
    # the receiver's clock tags drift by up to 5 ms and are reset by a millisecond at a time
    assert len(obs.t) == 120 and np.all(np.abs(np.diff(obs.t) - 30.0) <= 0.0011)
    assert obs.t[0] == (dt.datetime(2005, 4, 2) - dt.datetime(1980, 1, 6)).total_seconds()
    lines = (data / OBS).read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if "END OF HEADER" in line) + 1
    sats = [f"G{int(lines[start][32 + 3 * k + 1 : 32 + 3 * k + 3]):02d}" for k in range(8)]
    for k, name in enumerate(sats):  # the first epoch's record lines, split on whitespace
        words = lines[start + 1 + k].split()
        values = [float(w[: w.index(".") + 4]) for w in words]  # F14.3, then the flags
        j = obs.satellites.index(name)
        got = [obs.obs[c][0, j] for c in ("L1", "C1", "L2", "P2")]
        np.testing.assert_array_equal(got, values)
    assert np.isnan(obs.obs["C1"][0, obs.satellites.index("G01")])  # not tracked in the first epoch
    assert np.all(obs.lli["L1"] >= 0) and np.isnan(obs.clock_offset).all()


def test_rinex3_observations_equal_the_rinex2_epochs(data):
    two = read_observations(data / OBS)
    three = read_observations(OBS3)
    assert three.version == 3.04 and three.codes == {
        "G": ("C1C", "L1C", "C2W", "L2W"),
        "E": ("C1C", "L1C", "C5Q"),
    }
    np.testing.assert_array_equal(three.t, two.t[:3])  # the event record (flag 4) between epochs is skipped
    assert " ".join(three.satellites) == "E11 G03 G07 G08 G11 G19 G20 G24 G28"
    for name in three.satellites[1:]:
        j2, j3 = two.satellites.index(name), three.satellites.index(name)
        for c2, c3 in (("C1", "C1C"), ("L1", "L1C"), ("P2", "C2W"), ("L2", "L2W")):
            np.testing.assert_array_equal(three.obs[c3][:, j3], two.obs[c2][:3, j2])
    e11 = 0
    np.testing.assert_array_equal(three.obs["C1C"][:, e11], [22000000.123, 22000001.123, 22000002.123])
    assert np.all(three.lli["L1C"][:, e11] == 1) and np.isnan(three.obs["C5Q"][:, e11]).all()
    assert np.isnan(three.obs["C2W"][:, e11]).all() and np.isnan(three.obs["C5Q"][:, :-1]).all()
    assert three.system().tolist() == ["E"] + ["G"] * 8 and three.prn().tolist()[0] == 11


def test_navigation_rinex2_and_rinex3_agree(data):
    two = read_navigation(data / NAV)
    three = read_navigation(NAV3)
    assert len(two.records["prn"]) == 162 and two.leap_seconds == 13 == three.leap_seconds
    np.testing.assert_array_equal(two.ion_alpha, [1.118e-08, 1.49e-08, -5.96e-08, -5.96e-08])
    np.testing.assert_array_equal(two.ion_beta, [88060.0, 16380.0, -196600.0, -131100.0])
    np.testing.assert_array_equal(three.ion_alpha, two.ion_alpha)
    np.testing.assert_array_equal(three.ion_beta, two.ion_beta)
    assert three.skipped == {"R": 1} and len(three.records["prn"]) == 3
    for name in NAV_FIELDS:
        np.testing.assert_array_equal(three.records[name], two.records[name][:3], err_msg=name)
    first = two.records  # the file's first record, from its text
    assert first["prn"][0] == 1 and first["toc"][0] == gps_seconds(2005, 4, 2, 2)
    assert first["af0"][0] == 3.966595977540e-04 and first["sqrt_a"][0] == 5.153636478420e03
    assert first["toe"][0] == 525600.0 and first["week"][0] == 1316 and first["tgd"][0] == -3.259629011150e-09
    assert first["transmit_time"][0] == 519576.0 and first["fit_interval"][0] == 0.0


def _edited(src: Path, dst: Path, number: int, edit) -> Path:
    lines = src.read_text().splitlines()
    lines[number - 1] = edit(lines[number - 1])
    dst.write_text("\n".join(lines) + "\n")
    return dst


def test_malformed_files_name_file_and_line(data, tmp_path):
    o = data / OBS
    lines = o.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if "END OF HEADER" in line) + 2  # 1-based epoch line
    bad = _edited(o, tmp_path / "a.05o", start + 3, lambda s: s[:20] + "x" + s[21:])
    with pytest.raises(FormatError, match=rf"a\.05o:{start + 3}: expected a number for C1"):
        read_observations(bad)
    bad = _edited(o, tmp_path / "b.05o", start, lambda s: s[:35] + "X!" + s[37:])
    with pytest.raises(FormatError, match=rf"b\.05o:{start}: expected a satellite like G03"):
        read_observations(bad)
    bad = _edited(o, tmp_path / "c.05o", start, lambda s: s[:4] + "13" + s[6:])
    with pytest.raises(FormatError, match=rf"c\.05o:{start}: epoch date or time out of range"):
        read_observations(bad)
    (tmp_path / "d.05o").write_text("\n".join(lines[: start + 3]) + "\n")
    with pytest.raises(FormatError, match=r"d\.05o:\d+: epoch at line \d+: file ends inside its records"):
        read_observations(tmp_path / "d.05o")
    (tmp_path / "e.05o").write_text("\n".join(lines[: start - 2]) + "\n")
    with pytest.raises(FormatError, match=r"e\.05o: no END OF HEADER"):
        read_observations(tmp_path / "e.05o")
    with pytest.raises(FormatError, match=r"05n:1: not an observation file"):
        read_observations(data / NAV)
    bad = _edited(OBS3, tmp_path / "f.rnx", 14, lambda s: "X99" + s[3:])
    with pytest.raises(FormatError, match=r"f\.rnx:14: expected a satellite like G03"):
        read_observations(bad)
    bad = _edited(data / NAV, tmp_path / "g.05n", 14, lambda s: s[:25] + "Z" + s[26:])
    with pytest.raises(FormatError, match=r"g\.05n:14: expected a number for crs"):
        read_navigation(bad)
    bad = _edited(NAV3, tmp_path / "h.rnx", 16, lambda s: "Q" + s[1:])
    with pytest.raises(FormatError, match=r"h\.rnx:16: expected a navigation record"):
        read_navigation(bad)


def _rinex2_text(n_sat: int, types: list[str]) -> tuple[str, dict]:
    """A RINEX 2.11 file written here to the spec: 10 types (the header's type list wraps after 9, each
    satellite's record after 5 fields), 13 satellites (the epoch's list wraps after 12), a clock offset."""

    def label(text, name):
        return f"{text:<60}{name:<20}"

    type_lines = [f"{len(types):6d}" + "".join(f"{t:>6s}" for t in types[:9])]
    type_lines.append(" " * 6 + "".join(f"{t:>6s}" for t in types[9:]))
    lines = [label("     2.11           OBSERVATION DATA    M (MIXED)", "RINEX VERSION / TYPE")]
    lines += [label(t, "# / TYPES OF OBSERV") for t in type_lines]
    lines += [label("", "END OF HEADER")]
    sats = [f"G{k + 1:2d}" if k < 10 else f"R{k - 9:02d}" for k in range(n_sat)]
    values = {}
    head = " 23  9  7 18 59 58.0000000  0" + f"{n_sat:3d}" + "".join(sats[:12])
    lines.append(f"{head:<68}{-0.000123456:12.9f}")
    lines.append(" " * 32 + "".join(sats[12:]))
    for k, s in enumerate(sats):
        fields = []
        for j, _ in enumerate(types):
            v = 20000000.0 + 1000.0 * k + j + 0.125
            values[(s.replace(" ", "0"), j)] = v
            fields.append(f"{v:14.3f}{(k + j) % 2}{j % 10}")
        for a in range(0, len(fields), 5):
            lines.append("".join(fields[a : a + 5]))
    return "\n".join(lines) + "\n", values


def test_rinex2_wrapped_lists_and_records(tmp_path):
    types = ["C1", "L1", "D1", "S1", "P1", "P2", "L2", "D2", "S2", "C5"]
    text, values = _rinex2_text(13, types)
    (tmp_path / "wrap.23o").write_text(text)
    obs = read_observations(tmp_path / "wrap.23o")
    assert obs.codes["G"] == tuple(types) == obs.codes["R"] and len(obs.satellites) == 13
    assert obs.satellites[-3:] == ("R01", "R02", "R03") and obs.clock_offset[0] == -0.000123456
    for (sat, j), v in values.items():
        k = obs.satellites.index(sat)
        assert obs.obs[types[j]][0, k] == v
        assert obs.lli[types[j]][0, k] == (int(sat[1:]) - 1 + (10 if sat[0] == "R" else 0) + j) % 2
