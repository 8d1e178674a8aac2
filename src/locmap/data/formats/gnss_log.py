"""Android GnssLogger text files (``*_GnssLog.txt``, ``gnss_log.txt``): the ``Raw`` and ``Fix`` lines.

Each record type is described once in a ``# Raw,utcTimeMillis,...`` comment line; data lines are CSV whose
first field is the record type. Numbers are read as floats (an empty field is NaN), the text columns
(``TEXT_COLUMNS``) as strings; other record types (sensors, Status, Nav) are skipped. Times stay as logged:
``utcTimeMillis`` / ``UnixTimeMillis`` are UNIX milliseconds on UTC.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ...errors import FormatError

__all__ = ["GnssLog", "RECORDS", "TEXT_COLUMNS", "read_gnss_log"]

RECORDS = ("Raw", "Fix")
TEXT_COLUMNS = frozenset({"Provider", "CodeType", "SignalType"})


@dataclass(frozen=True)
class GnssLog:
    """The ``Raw`` and ``Fix`` records of a GnssLogger file: each maps its column names to ``(n,)`` arrays
    (float, NaN where empty; strings for ``TEXT_COLUMNS``) and ``lines`` to the rows' 1-based line numbers."""

    path: str
    raw: Mapping[str, np.ndarray]
    fix: Mapping[str, np.ndarray]


def read_gnss_log(path) -> GnssLog:
    """Read the Raw and Fix records of a GnssLogger file (FormatError naming the line of a malformed one)."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise FormatError(path, None, f"cannot read a GnssLogger text file ({e})") from None
    columns: dict[str, list[str]] = {}
    rows: dict[str, list[list]] = {r: [] for r in RECORDS}
    for number, line in enumerate(text, start=1):
        if line.startswith("#"):
            parts = [p.strip() for p in line[1:].split(",")]
            if parts[0] in RECORDS and len(parts) > 1:
                columns[parts[0]] = parts[1:]
            continue
        parts = line.split(",")
        kind = parts[0].strip()
        if kind not in RECORDS:
            continue
        names = columns.get(kind)
        if names is None:
            raise FormatError(path, number, f"{kind} line before its '# {kind},...' header line")
        values = parts[1:]
        if len(values) < len(names):
            raise FormatError(path, number, f"{kind} line has {len(values)} fields, its header {len(names)}")
        rows[kind].append(
            [number] + [_value(path, number, n, v) for n, v in zip(names, values, strict=False)]
        )
    if not rows["Raw"] and not rows["Fix"]:
        raise FormatError(path, None, "no Raw or Fix lines: not a GnssLogger file")
    return GnssLog(str(path), *(_table(columns.get(k, []), rows[k]) for k in RECORDS))


def _value(path, number, name, text):
    text = text.strip()
    if name in TEXT_COLUMNS:
        return text
    if not text:
        return np.nan
    try:
        return float(text)
    except ValueError:
        raise FormatError(path, number, f"expected a number for {name}, got {text!r}") from None


def _table(names, rows) -> dict[str, np.ndarray]:
    out = {"lines": np.array([r[0] for r in rows], dtype=np.int64)}
    for k, name in enumerate(names):
        values = [r[k + 1] for r in rows]
        out[name] = np.array(values, dtype=object if name in TEXT_COLUMNS else float)
    return out
