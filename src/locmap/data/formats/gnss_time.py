"""The one clock of locmap's GNSS data: seconds of GPS time since the GPS epoch, 1980-01-06 00:00:00.

GPS time runs without leap seconds; UTC = GPS - (GPS - UTC) with GPS - UTC = 18 s since 2017-01-01. A float64
count of seconds resolves about 0.2 us in 2030, where a satellite moves under a millimetre. RINEX epochs are
calendar dates on GPS time (``gps_seconds``); Android's 2021 ``millisSinceGpsEpoch`` is this clock in
milliseconds; its ``utcTimeMillis`` / ``UnixTimeMillis`` (2022 onwards) are UNIX milliseconds on UTC
(``unix_millis_to_gps``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["GPS_EPOCH_UNIX", "LEAP_SECONDS", "gps_seconds", "unix_millis_to_gps"]

GPS_EPOCH_UNIX = 315964800  # 1980-01-06 00:00:00 UTC in UNIX seconds (GPS - UTC was 0 then)
# (UNIX second from which it holds, GPS - UTC [s]): the leap seconds of IERS Bulletin C
LEAP_SECONDS = (
    (362793600, 1),  # 1981-07-01
    (394329600, 2),  # 1982-07-01
    (425865600, 3),  # 1983-07-01
    (489024000, 4),  # 1985-07-01
    (567993600, 5),  # 1988-01-01
    (631152000, 6),  # 1990-01-01
    (662688000, 7),  # 1991-01-01
    (709948800, 8),  # 1992-07-01
    (741484800, 9),  # 1993-07-01
    (773020800, 10),  # 1994-07-01
    (820454400, 11),  # 1996-01-01
    (867715200, 12),  # 1997-07-01
    (915148800, 13),  # 1999-01-01
    (1136073600, 14),  # 2006-01-01
    (1230768000, 15),  # 2009-01-01
    (1341100800, 16),  # 2012-07-01
    (1435708800, 17),  # 2015-07-01
    (1483228800, 18),  # 2017-01-01
)


def gps_seconds(year, month, day, hour=0, minute=0, second=0.0):
    """Seconds since the GPS epoch of calendar dates on the GPS time scale (vectorized, Gregorian)."""
    days = _days_from_civil(np.asarray(year), np.asarray(month), np.asarray(day)) - _days_from_civil(
        np.asarray(1980), np.asarray(1), np.asarray(6)
    )
    return days * 86400.0 + np.asarray(hour) * 3600.0 + np.asarray(minute) * 60.0 + np.asarray(second, float)


def unix_millis_to_gps(millis):
    """GPS seconds of UNIX times [ms, UTC]: ms / 1000 - 315964800 + (GPS - UTC) at that time."""
    unix = np.asarray(millis, dtype=float) / 1000.0
    starts = np.array([s for s, _ in LEAP_SECONDS], dtype=float)
    leaps = np.concatenate([[0.0], [float(n) for _, n in LEAP_SECONDS]])
    return unix - GPS_EPOCH_UNIX + leaps[np.searchsorted(starts, unix, side="right")]


def _days_from_civil(y, m, d):
    """Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's civil-days algorithm)."""
    y = y - (m <= 2)
    era = np.floor_divide(y, 400)
    yoe = y - era * 400
    doy = (153 * (m + np.where(m > 2, -3, 9)) + 2) // 5 + d - 1
    doe = yoe * 365 + yoe // 4 - yoe // 100 + doy
    return era * 146097 + doe - 719468
