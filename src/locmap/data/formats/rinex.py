"""RINEX 2.x and 3.x observation files and GPS navigation files, read into plain containers of arrays.

Layouts from the RINEX 2.10 and 3.04 specifications (IGS/RTCM), column for column. Times are GPS seconds
(``locmap.data.formats.gnss_time``). Satellites are named as RINEX 3 does, system letter and two-digit
number (``"G03"``); a RINEX 2 file's blank system letter means GPS. An observation that is blank or exactly
zero is missing (NaN), as writers fill absent fields both ways. Event records (epoch flags 2-5) and cycle-slip
records (flag 6) are skipped; power-failure epochs (flag 1) are kept.

Navigation files give the GPS broadcast ephemerides of IS-GPS-200 (``NAV_FIELDS``, one entry per record, in
the file's units: seconds, metres, radians and radians/s); records of other systems in a RINEX 3 file are
counted and skipped.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ...errors import FormatError
from .gnss_time import gps_seconds

__all__ = ["NAV_FIELDS", "RinexNavigation", "RinexObservations", "read_navigation", "read_observations"]

# The broadcast orbit fields, in record order (RINEX 2.10 table A4 / 3.04 table A6). ``toc`` is GPS seconds,
# ``toe`` and ``transmit_time`` seconds of the GPS ``week``; ``fit_interval`` hours (0 in old files: 4 h).
NAV_FIELDS = (
    "prn toc af0 af1 af2 iode crs delta_n m0 cuc e cus sqrt_a toe cic omega0 cis i0 crc omega omega_dot "
    "idot codes_l2 week l2p_flag accuracy health tgd iodc transmit_time fit_interval"
).split()
_NAV_LINES_V3 = {"G": 8, "E": 8, "J": 8, "C": 8, "I": 8, "R": 4, "S": 4}
_FIELD = 16  # an observation: F14.3, loss of lock indicator, signal strength


@dataclass(frozen=True)
class RinexObservations:
    """Observations of one RINEX file.

    ``t`` ``(N,)`` epochs [GPS s, the receiver's clock], ``satellites`` ``(K,)`` names, ``obs`` maps each
    observation code (RINEX 2 ``"C1"``, RINEX 3 ``"C1C"``) to ``(N, K)`` values (pseudoranges [m], carrier
    phase [cycles], Doppler [Hz], signal strength), NaN where absent; ``lli`` the same codes to ``(N, K)``
    loss-of-lock indicators (bit 0: cycle slip possible). ``codes`` maps each system letter to its codes in
    file order. ``approx_xyz`` is the header's APPROX POSITION XYZ [m ECEF], ``antenna_hen`` its antenna
    height, east and north offsets [m]; ``clock_offset`` ``(N,)`` the receiver clock offsets the file
    reports [s] (NaN where it reports none).
    """

    path: str
    version: float
    marker: str
    approx_xyz: np.ndarray
    antenna_hen: np.ndarray
    interval: float | None
    codes: Mapping[str, tuple[str, ...]]
    t: np.ndarray
    satellites: tuple[str, ...]
    obs: Mapping[str, np.ndarray]
    lli: Mapping[str, np.ndarray]
    clock_offset: np.ndarray

    def system(self) -> np.ndarray:
        """The system letter of each satellite ``(K,)``."""
        return np.array([s[0] for s in self.satellites])

    def prn(self) -> np.ndarray:
        """The satellite numbers ``(K,)`` within their systems."""
        return np.array([int(s[1:]) for s in self.satellites])


@dataclass(frozen=True)
class RinexNavigation:
    """GPS broadcast ephemerides of one navigation file: ``records`` maps each name of ``NAV_FIELDS`` to
    ``(R,)`` values; ``ion_alpha``, ``ion_beta`` ``(4,)`` the Klobuchar coefficients (s, s/semicircle^n and
    s, s/semicircle^n; None when absent), ``leap_seconds`` GPS - UTC when given, ``skipped`` the records of
    other systems by letter."""

    path: str
    version: float
    records: Mapping[str, np.ndarray]
    ion_alpha: np.ndarray | None = None
    ion_beta: np.ndarray | None = None
    leap_seconds: int | None = None
    skipped: Mapping[str, int] = field(default_factory=dict)


def read_observations(path) -> RinexObservations:
    """Read a RINEX 2.x or 3.x observation file (FormatError naming the file and line when malformed)."""
    lines, header, end, version, system = _open(path, "O", "an observation file")
    if version >= 3.0:
        codes = _codes_v3(path, lines, header)
        epochs = _epochs_v3(path, lines, end, codes)
    else:
        codes = _codes_v2(path, lines, header, system)
        epochs = _epochs_v2(path, lines, end, codes, system)
    if not epochs:
        raise FormatError(path, None, "no observation epochs after the header")
    return _assemble(path, lines, header, version, codes, epochs)


def read_navigation(path) -> RinexNavigation:
    """Read the GPS records of a RINEX 2.x GPS or 3.x (GPS or mixed) navigation file."""
    lines, header, end, version, _ = _open(path, "N", "a GPS navigation file")
    if version < 3.0:
        alpha = _floats(path, lines, header, "ION ALPHA", 2, 12, 4)
        beta = _floats(path, lines, header, "ION BETA", 2, 12, 4)
    else:
        alpha = beta = None
        for i in header.get("IONOSPHERIC CORR", []):
            name = lines[i][:4]
            if name in ("GPSA", "GPSB"):
                values = _floats(path, lines, {name: [i]}, name, 5, 12, 4)
                alpha, beta = (values, beta) if name == "GPSA" else (alpha, values)
    leap = None
    if "LEAP SECONDS" in header:
        i = header["LEAP SECONDS"][0]
        leap = int(_number(path, i + 1, lines[i][:6], "leap seconds"))
    rows, skipped = _nav_records(path, lines, end, version)
    if not rows:
        raise FormatError(path, None, "no GPS navigation records after the header")
    a = np.array(rows)
    records = {name: a[:, k] for k, name in enumerate(NAV_FIELDS)}
    records["prn"] = records["prn"].astype(np.int64)
    return RinexNavigation(str(path), version, records, alpha, beta, leap, skipped)


def _open(path, kind: str, what: str):
    """The lines of a RINEX file, its header labels, the index of the first line after the header, its
    version and satellite system; FormatError unless its file type is ``kind`` (``what`` names it)."""
    lines = _lines(path)
    header, end = _header(path, lines)
    version, found, system = _version(path, lines)
    if found != kind:
        raise FormatError(path, 1, f"not {what} (file type {found!r}; expected {kind!r})")
    return lines, header, end, version, system


def _lines(path) -> list[str]:
    try:
        with open(path, encoding="ascii", errors="strict") as f:
            return f.read().splitlines()
    except UnicodeDecodeError as e:
        raise FormatError(path, None, f"not a RINEX text file ({e.reason} at byte {e.start})") from None
    except OSError as e:
        raise FormatError(path, None, f"cannot read the file ({e.strerror})") from None


def _header(path, lines) -> tuple[dict[str, list[int]], int]:
    """Header labels (columns 61-80) to their line indices, and the index of the first line after it."""
    labels: dict[str, list[int]] = {}
    for i, line in enumerate(lines):
        label = line[60:80].strip()
        if label == "END OF HEADER":
            return labels, i + 1
        labels.setdefault(label, []).append(i)
    raise FormatError(path, None, "no END OF HEADER line")


def _version(path, lines) -> tuple[float, str, str]:
    first = lines[0] if lines else ""
    if first[60:80].strip() != "RINEX VERSION / TYPE":
        raise FormatError(path, 1, "expected RINEX VERSION / TYPE in columns 61-80 of the first line")
    version = _number(path, 1, first[:9], "RINEX version")
    if not 2.0 <= version < 4.0:
        raise FormatError(path, 1, f"RINEX version {version} is not read (2.x and 3.x are)")
    return version, first[20:21].upper(), (first[40:41].strip() or "G").upper()


def _codes_v2(path, lines, header, system) -> dict[str, tuple[str, ...]]:
    where = header.get("# / TYPES OF OBSERV")
    if not where:
        raise FormatError(path, None, "no # / TYPES OF OBSERV header line")
    n = int(_number(path, where[0] + 1, lines[where[0]][:6], "number of observation types"))
    types = [lines[i][6 + 6 * k : 12 + 6 * k].strip() for i in where for k in range(9)]
    types = [c for c in types if c][:n]
    if len(types) != n:
        raise FormatError(path, where[0] + 1, f"{n} observation types announced, {len(types)} listed")
    systems = "GRESJCI" if system == "M" else system
    return {s: tuple(types) for s in systems}


def _codes_v3(path, lines, header) -> dict[str, tuple[str, ...]]:
    where = header.get("SYS / # / OBS TYPES")
    if not where:
        raise FormatError(path, None, "no SYS / # / OBS TYPES header line")
    codes: dict[str, list[str]] = {}
    counts: dict[str, tuple[int, int]] = {}
    current = None
    for i in where:
        line = lines[i]
        if line[0] != " ":
            current = line[0]
            counts[current] = (int(_number(path, i + 1, line[3:6], "number of observation types")), i + 1)
            codes[current] = []
        elif current is None:
            raise FormatError(path, i + 1, "SYS / # / OBS TYPES continuation without a system letter")
        codes[current] += [c for c in (line[7 + 4 * k : 10 + 4 * k].strip() for k in range(13)) if c]
    for s, (n, number) in counts.items():
        if len(codes[s]) != n:
            raise FormatError(path, number, f"system {s}: {n} observation types announced, {len(codes[s])}")
    return {s: tuple(c) for s, c in codes.items()}


def _epochs_v2(path, lines, i, codes, system) -> list:
    """Epoch records of a RINEX 2 file: (t, clock offset, {satellite: (line number, values, lli)})."""
    n_types = len(next(iter(codes.values())))
    per_sat = (n_types + 4) // 5
    epochs = []
    while (i := _nonblank(lines, i)) < len(lines):
        line, number = lines[i], i + 1
        flag, n_sat = _flag_and_count(path, number, line[28:29], line[29:32])
        if flag > 1 and flag != 6:
            i += 1 + n_sat  # an event: n_sat header or comment lines follow
            continue
        t = _epoch_time(path, number, line, two_digit=True)
        names, i = _satellite_list(path, lines, i, n_sat, system)
        clock = _clock(path, number, line[68:80])
        sats = {}
        for name in names:
            if i + per_sat > len(lines):
                raise FormatError(path, len(lines), f"epoch at line {number}: file ends inside its records")
            text = "".join(lines[j][:80].ljust(80) for j in range(i, i + per_sat))
            if name[0] not in codes:
                raise FormatError(path, number, f"satellite {name} is not of the file's system {system}")
            sats[name] = _observations(path, i + 1, text, codes[name[0]], per_line=5, width=80)
            i += per_sat
        if flag != 6:
            epochs.append((number, t, clock, sats))
    return epochs


def _epochs_v3(path, lines, i, codes) -> list:
    epochs = []
    while (i := _nonblank(lines, i)) < len(lines):
        line, number = lines[i], i + 1
        if line[0] != ">":
            raise FormatError(path, number, "expected an epoch record starting with '>'")
        flag, n_sat = _flag_and_count(path, number, line[31:32], line[32:35])
        i += 1
        if flag > 1 and flag != 6:
            i += n_sat
            continue
        t = _epoch_time(path, number, line, two_digit=False)
        clock = _clock(path, number, line[41:56])
        sats = {}
        for j in range(i, i + n_sat):
            if j >= len(lines):
                raise FormatError(path, len(lines), f"epoch at line {number}: file ends inside its records")
            rec = lines[j]
            name = _sat_name(path, j + 1, rec[:3], "G")
            if name[0] not in codes:
                raise FormatError(
                    path, j + 1, f"satellite {name}: system {name[0]} has no SYS / # / OBS TYPES"
                )
            sats[name] = _observations(path, j + 1, rec[3:], codes[name[0]], per_line=None, width=None)
        i += n_sat
        if flag != 6:
            epochs.append((number, t, clock, sats))
    return epochs


def _nonblank(lines, i) -> int:
    """The index of the first line from ``i`` on that is not blank (``len(lines)`` when none is)."""
    while i < len(lines) and not lines[i].strip():
        i += 1
    return i


def _flag_and_count(path, number, flag, count) -> tuple[int, int]:
    """An epoch record's flag and its number of satellites (or of event lines), from their columns."""
    return _int(path, number, flag, "epoch flag"), _int(path, number, count, "satellites")


def _epoch_time(path, number, line, *, two_digit: bool) -> float:
    cols = ((1, 3), (4, 6), (7, 9), (10, 12), (13, 15), (15, 26)) if two_digit else (
        (2, 6), (7, 9), (10, 12), (13, 15), (16, 18), (18, 29)
    )  # fmt: skip
    what = ("year", "month", "day", "hour", "minute", "second")
    v = [_number(path, number, line[a:b], w) for (a, b), w in zip(cols, what, strict=True)]
    if two_digit:
        v[0] += 1900 if v[0] >= 80 else 2000
    if not (1 <= v[1] <= 12 and 1 <= v[2] <= 31 and 0 <= v[3] < 24 and 0 <= v[4] < 60 and 0 <= v[5] < 61):
        raise FormatError(path, number, "epoch date or time out of range")
    return float(gps_seconds(int(v[0]), int(v[1]), int(v[2]), int(v[3]), int(v[4]), v[5]))


def _satellite_list(path, lines, i, n_sat, system) -> tuple[list[str], int]:
    """The RINEX 2 epoch's satellite names (12 per line from column 33) and the index after the list."""
    names = []
    while len(names) < n_sat:
        if i >= len(lines):
            raise FormatError(path, len(lines), "file ends inside an epoch's satellite list")
        line = lines[i]
        for k in range(min(12, n_sat - len(names))):
            names.append(_sat_name(path, i + 1, line[32 + 3 * k : 35 + 3 * k], system))
        i += 1
    return names, i


def _sat_name(path, number, text, system) -> str:
    letter = text[:1].strip() or ("G" if system in ("G", "M") else system)
    try:
        prn = int(text[1:3])
    except ValueError:
        raise FormatError(path, number, f"expected a satellite like G03, got {text!r}") from None
    if letter not in "GRESJCI" or not 1 <= prn <= 99:
        raise FormatError(path, number, f"expected a satellite like G03, got {text!r}")
    return f"{letter}{prn:02d}"


def _observations(path, number, text, codes, *, per_line, width):
    """Values and LLIs of one satellite's fields (16 columns each); RINEX 2 wraps 5 fields a line."""
    values, lli = [], []
    for k, code in enumerate(codes):
        start = (k // per_line) * width + (k % per_line) * _FIELD if per_line else k * _FIELD
        f = text[start : start + _FIELD]
        line = number + (k // per_line if per_line else 0)
        v = f[:14].strip()
        values.append(_number(path, line, v, code) if v else np.nan)
        flag = f[14:15].strip()
        lli.append(_int(path, line, flag, f"{code} loss of lock indicator") if flag else 0)
    return number, values, lli


def _clock(path, number, text) -> float:
    text = text.strip()
    return _number(path, number, text, "receiver clock offset") if text else np.nan


def _assemble(path, lines, header, version, codes, epochs) -> RinexObservations:
    sats = sorted({s for *_, recs in epochs for s in recs})
    column = {s: k for k, s in enumerate(sats)}
    all_codes = list(dict.fromkeys(c for cs in codes.values() for c in cs))
    n, k = len(epochs), len(sats)
    obs = {c: np.full((n, k), np.nan) for c in all_codes}
    lli = {c: np.zeros((n, k), dtype=np.int8) for c in all_codes}
    t = np.empty(n)
    clock = np.empty(n)
    for e, (_, te, ce, recs) in enumerate(epochs):
        t[e], clock[e] = te, ce
        for name, (_, values, flags) in recs.items():
            j = column[name]
            for code, v, f in zip(codes[name[0]], values, flags, strict=True):
                obs[code][e, j] = np.nan if v == 0.0 else v
                lli[code][e, j] = f
    bad = np.flatnonzero(np.diff(t) < 0)
    if len(bad):
        raise FormatError(path, epochs[bad[0] + 1][0], "epochs must be in time order")
    xyz = _floats(path, lines, header, "APPROX POSITION XYZ", 0, 14, 3)
    hen = _floats(path, lines, header, "ANTENNA: DELTA H/E/N", 0, 14, 3)
    interval = None
    if "INTERVAL" in header:
        i = header["INTERVAL"][0]
        interval = _number(path, i + 1, lines[i][:10], "interval")
    marker = lines[header["MARKER NAME"][0]][:60].strip() if "MARKER NAME" in header else ""
    return RinexObservations(
        str(path),
        version,
        marker,
        np.full(3, np.nan) if xyz is None else xyz,
        np.zeros(3) if hen is None else hen,
        interval,
        codes,
        t,
        tuple(sats),
        obs,
        lli,
        clock,
    )


def _nav_records(path, lines, i, version) -> tuple[list[list[float]], dict[str, int]]:
    rows, skipped = [], {}
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
            continue
        number = i + 1
        if version >= 3.0:
            letter = line[0]
            if letter not in _NAV_LINES_V3:
                raise FormatError(
                    path, number, f"expected a navigation record like 'G01 2005 ...', got {line[:3]!r}"
                )
            n_lines, offset = _NAV_LINES_V3[letter], 4
            if letter != "G":
                skipped[letter] = skipped.get(letter, 0) + 1
                i += n_lines
                continue
        else:
            n_lines, offset = 8, 3
        if i + n_lines > len(lines):
            raise FormatError(path, len(lines), f"record at line {number}: file ends inside it")
        rows.append(_nav_record(path, lines, i, version, offset))
        i += n_lines
    return rows, skipped


def _nav_record(path, lines, i, version, offset) -> list[float]:
    line = lines[i]
    number = i + 1
    if version >= 3.0:
        prn = _sat_name(path, number, line[:3], "G")[1:]
        cols = ((4, 8), (9, 11), (12, 14), (15, 17), (18, 20), (21, 23))
        first = 23
    else:
        prn = line[:2]
        cols = ((3, 5), (6, 8), (9, 11), (12, 14), (15, 17), (17, 22))
        first = 22
    what = ("year", "month", "day", "hour", "minute", "second")
    v = [_number(path, number, line[a:b], w) for (a, b), w in zip(cols, what, strict=True)]
    if version < 3.0:
        v[0] += 1900 if v[0] >= 80 else 2000
    toc = float(gps_seconds(int(v[0]), int(v[1]), int(v[2]), int(v[3]), int(v[4]), v[5]))
    row = [_number(path, number, prn, "satellite number"), toc]
    row += [_nav_number(path, number, line[first + 19 * k : first + 19 * (k + 1)], f) for k, f in
            enumerate(NAV_FIELDS[2:5])]  # fmt: skip
    names = iter(NAV_FIELDS[5:])
    for j in range(i + 1, i + 8):
        text = lines[j]
        for k in range(4):
            name = next(names, None)
            if name is None:
                break
            row.append(_nav_number(path, j + 1, text[offset + 19 * k : offset + 19 * (k + 1)], name))
    return row


def _nav_number(path, number, text, name) -> float:
    """A D19.12 field; blank (a spare or an unset fit interval) reads 0."""
    text = text.strip()
    return _number(path, number, text.replace("D", "E").replace("d", "e"), name) if text else 0.0


def _floats(path, lines, header, label, start, width, count):
    """``count`` numbers ``width`` columns wide from ``start`` on header line ``label`` (None if absent)."""
    if label not in header:
        return None
    i = header[label][0]
    fields = [lines[i][start + width * k : start + width * (k + 1)] for k in range(count)]
    return np.array([_number(path, i + 1, f.replace("D", "E"), label) for f in fields])


def _number(path, number, text, what) -> float:
    try:
        v = float(text)
    except ValueError:
        raise FormatError(path, number, f"expected a number for {what}, got {text.strip()!r}") from None
    if not np.isfinite(v):
        raise FormatError(path, number, f"{what} must be finite, got {text.strip()!r}")
    return v


def _int(path, number, text, what) -> int:
    text = text.strip()
    if not text:
        return 0
    if not text.isdigit():
        raise FormatError(path, number, f"expected a whole number for {what}, got {text!r}")
    return int(text)
