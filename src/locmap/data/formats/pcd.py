"""PCL's PCD point-cloud files (ASCII and binary) into a PointCloud, and back.

The header is ASCII, one entry a line (``#`` starts a comment), in the order VERSION, FIELDS, SIZE, TYPE,
COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS, DATA. TYPE is I (signed), U (unsigned) or F (float), SIZE its bytes
(1, 2, 4 or 8), COUNT the elements of a field (default 1); a field named ``_`` is padding. WIDTH x HEIGHT is
POINTS (HEIGHT 1 for an unorganized cloud). The data start right after the DATA line: ``ascii`` has one point
a line (``nan`` marks an invalid value), ``binary`` the packed little-endian records. ``binary_compressed``
(LZF, column-wise) is not read. VERSION .5 files without VIEWPOINT (the bunny scans) read too.
"""

from __future__ import annotations

import numpy as np

from ...errors import FormatError
from .pointcloud import (
    PointCloud,
    ascii_rows,
    check_cloud,
    data_lines,
    header_lines,
    read_bytes,
    write_atomic_bytes,
)

__all__ = ["read_pcd", "write_pcd"]

_KINDS = {"I": ("i", (1, 2, 4, 8)), "U": ("u", (1, 2, 4, 8)), "F": ("f", (4, 8))}
_ENTRIES = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")


def read_pcd(path) -> PointCloud:
    """Read a PCD file (ASCII or binary data); FormatError names the file, the line and what was wrong."""
    raw = read_bytes(path)
    header, line_of, offset, nlines = _header(path, raw)
    names, dtype, n = _layout(path, header, line_of)
    data = header["DATA"][0].lower()
    if data == "ascii":
        lines, numbers = data_lines(raw, offset, nlines + 1)
        if len(lines) != n:
            raise FormatError(path, None, f"POINTS says {n} points, the ASCII data has {len(lines)} lines")
        width = sum(int(np.prod(dtype[k].shape, dtype=int)) for k in dtype.names)
        values = ascii_rows(path, lines, numbers, width, " ".join(names))
        records = _columns(values, dtype)
    elif data == "binary":
        size = n * dtype.itemsize
        if len(raw) - offset < size:
            raise FormatError(
                path,
                None,
                f"binary data holds {len(raw) - offset} bytes, {n} points of {dtype.itemsize} need {size}",
            )
        records = np.frombuffer(raw, dtype=dtype, count=n, offset=offset)
    else:
        raise FormatError(path, line_of["DATA"], f"DATA {data!r} is not read (ascii or binary)")
    xyz = np.column_stack([records[c].astype(np.float64) for c in "xyz"]) if n else np.zeros((0, 3))
    fields = {k: np.array(records[k]) for k in dtype.names if k not in "xyz" and not k.startswith("_")}
    return PointCloud(xyz, fields)


def write_pcd(path, points, fields=None, *, binary: bool = False) -> None:
    """Write ``points`` ``(N, 3)`` and optional per-point ``fields`` (name -> ``(N,)`` or ``(N, count)``) as
    PCD v0.7, ASCII or binary, atomically. Each field keeps its numpy type (float32 stays F 4)."""
    xyz, extra = check_cloud(points, fields)
    columns = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], **extra}
    names, sizes, types, counts, dt = [], [], [], [], []
    for name, v in columns.items():
        kind = {"f": "F", "i": "I", "u": "U"}.get(v.dtype.kind)
        if kind is None:
            v = columns[name] = v.astype(np.float64)
            kind = "F"
        count = 1 if v.ndim == 1 else v.shape[1]
        names.append(name)
        sizes.append(str(v.dtype.itemsize))
        types.append(kind)
        counts.append(str(count))
        dt.append((name, v.dtype.newbyteorder("<"), (count,) if count > 1 else ()))
    n = len(xyz)
    head = (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {' '.join(names)}\nSIZE {' '.join(sizes)}\nTYPE {' '.join(types)}\n"
        f"COUNT {' '.join(counts)}\n"
        f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {'binary' if binary else 'ascii'}\n"
    )
    if binary:
        records = np.empty(n, dtype=np.dtype(dt))
        for name, v in columns.items():
            records[name] = v
        body = records.tobytes()
    else:
        body = _ascii_body(list(columns.values())).encode()
    write_atomic_bytes(path, head.encode() + body)


def _header(path, raw: bytes):
    """Header entries by keyword (their tokens), the line of each, the data's byte offset, the header's
    line count."""
    header, line_of = {}, {}
    for number, text, pos in header_lines(path, raw, "a DATA line"):
        if not text or text.startswith("#"):
            continue
        key, *values = text.split()
        if key.upper() not in _ENTRIES:
            raise FormatError(
                path, number, f"unknown header entry {key!r}; expected one of {', '.join(_ENTRIES)}"
            )
        if not values:
            raise FormatError(path, number, f"{key} has no value")
        header[key.upper()] = values
        line_of[key.upper()] = number
        if key.upper() == "DATA":
            return header, line_of, pos, number


def _layout(path, header, line_of):
    """Field names, the record dtype and the point count, checked against each other."""
    for key in ("FIELDS", "SIZE", "TYPE"):
        if key not in header:
            raise FormatError(path, line_of["DATA"], f"the header has no {key} line before DATA")
    names = header["FIELDS"]
    counts = header.get("COUNT", ["1"] * len(names))
    for key, values in (("SIZE", header["SIZE"]), ("TYPE", header["TYPE"]), ("COUNT", counts)):
        if len(values) != len(names):
            raise FormatError(path, line_of[key], f"{key} has {len(values)} entries for {len(names)} FIELDS")
    for c in "xyz":
        if c not in names:
            raise FormatError(path, line_of["FIELDS"], f"FIELDS has no {c!r} (got {' '.join(names)})")
    dt, seen = [], set()
    for i, (name, size, kind, count) in enumerate(
        zip(names, header["SIZE"], header["TYPE"], counts, strict=True)
    ):
        code, sizes = _KINDS.get(kind.upper(), (None, ()))
        if code is None:
            raise FormatError(path, line_of["TYPE"], f"TYPE {kind!r} of field {name!r} is not I, U or F")
        if not size.isdigit() or int(size) not in sizes:
            raise FormatError(
                path, line_of["SIZE"], f"SIZE {size!r} of field {name!r} ({kind}) is not one of {sizes}"
            )
        if not count.isdigit() or int(count) < 1:
            raise FormatError(
                path, line_of.get("COUNT"), f"COUNT {count!r} of field {name!r} is not a positive integer"
            )
        label = f"_pad{i}" if name == "_" else name
        if label in seen:
            raise FormatError(path, line_of["FIELDS"], f"field {name!r} appears twice")
        seen.add(label)
        dt.append((label, np.dtype(f"<{code}{size}"), (int(count),) if int(count) > 1 else ()))
    n = _count(path, header, line_of)
    return names, np.dtype(dt), n


def _count(path, header, line_of) -> int:
    def number(key):
        value = header[key][0]
        if not value.isdigit():
            raise FormatError(path, line_of[key], f"{key} {value!r} is not a non-negative integer")
        return int(value)

    width = number("WIDTH") if "WIDTH" in header else None
    height = number("HEIGHT") if "HEIGHT" in header else 1
    n = number("POINTS") if "POINTS" in header else None
    if n is None and width is None:
        raise FormatError(path, line_of["DATA"], "the header has neither POINTS nor WIDTH")
    if n is None:
        n = width * height
    if width is not None and width * height != n:
        raise FormatError(
            path, line_of.get("POINTS"), f"POINTS {n} is not WIDTH x HEIGHT = {width} x {height}"
        )
    return n


def _columns(values: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """ASCII rows ``(N, sum of counts)`` into records of ``dtype`` (integers from their float text)."""
    records = np.empty(len(values), dtype=dtype)
    col = 0
    for name in dtype.names:
        width = int(np.prod(dtype[name].shape, dtype=int))
        block = values[:, col : col + width]
        records[name] = block[:, 0] if dtype[name].shape == () else block
        col += width
    return records


def _ascii_body(columns) -> str:
    """One line per point: floats in the shortest text that reads back to the same value, integers as such."""
    parts = []
    for v in columns:
        block = v.reshape(len(v), -1)
        if v.dtype.kind == "f":
            parts.append(np.char.mod("%.17g" if v.dtype == np.float64 else "%.9g", block))
        else:
            parts.append(np.char.mod("%d", block))
    if not parts or len(columns[0]) == 0:
        return ""
    table = np.concatenate(parts, axis=1)
    return "\n".join(" ".join(row) for row in table.tolist()) + "\n"
